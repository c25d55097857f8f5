"""The figures and files of a robustness matrix: Wilson intervals, per-pair aggregates, the
Markdown table and the heatmap (:mod:`flipper_rl.experiments.robustness` runs the episodes)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np

from flipper_rl.control.evaluation import EpisodeResult, summarize
from flipper_rl.storage import atomic_write_bytes, save_figure, write_text

WILSON_Z = NormalDist().inv_cdf(0.975)
"""Normal quantile of the 95 % Wilson interval (1.95996...)."""


def plain(value: Any, where: str) -> Any:
    """``value`` as JSON data (a dataclass as its fields): what the spec stores and compares."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__, **plain(dataclasses.asdict(value), where)}
    if isinstance(value, dict):
        return {str(k): plain(v, where) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v, where) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise ValueError(f"{where}: {value!r} is not JSON data or a dataclass (the spec must store it)")


def write_json_file(path: Path, data: Any, what: str) -> None:
    """Atomically write ``data`` as JSON to ``path``, creating its folders.

    Raises:
        StorageError: The OS refused the write.
    """
    atomic_write_bytes(path, lambda f: f.write(json.dumps(data, indent=1).encode() + b"\n"), what, parents=True)


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (as ``scipy.stats.binomtest(k, n)
    .proportion_ci(method="wilson")``, without the dependency)."""
    if not (isinstance(n, int) and isinstance(successes, int) and 0 <= successes <= n and n >= 1):
        raise ValueError(f"wilson_interval needs whole numbers 0 <= successes <= n, n >= 1; got {successes}, {n}")
    p, z2 = successes / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # exact at the ends: rounding must not put the bound a hair off 0 or 1
    return (0.0 if successes == 0 else centre - half), (1.0 if successes == n else centre + half)


def aggregate(rows: Sequence[dict]) -> dict:
    """One pair's figures from its per-episode results (``dataclasses.asdict(EpisodeResult)`` dicts)."""
    names = [f.name for f in dataclasses.fields(EpisodeResult)]
    out = summarize([EpisodeResult(**{k: r[k] for k in names if k in r}) for r in rows])
    for what, key in (("success", "success"), ("flip", "flipped")):
        known = [bool(r[key]) for r in rows if r.get(key) is not None]
        out[f"{what}es" if what == "success" else f"{what}s"] = sum(known) if known else None
        out[f"{what}_ci95"] = list(wilson_interval(sum(known), len(known))) if known else None
    margins = [r["min_stability_margin_deg"] for r in rows if r.get("min_stability_margin_deg") is not None]
    out["min_stability_margin_deg"] = float(min(margins)) if margins else None
    out["p5_stability_margin_deg"] = float(np.percentile(margins, 5)) if margins else None
    held = [r["min_sustained_margin_deg"] for r in rows if r.get("min_sustained_margin_deg") is not None]
    out["min_sustained_margin_deg"] = float(min(held)) if held else None
    # a diverged simulation is counted apart: neither a success nor a tip-over (None: older chunks)
    failed = [bool(r["physics_failure"]) for r in rows if r.get("physics_failure") is not None]
    out["physics_failures"] = sum(failed) if failed else None
    out.update(_stops(rows))
    return out


def is_stop(row: dict) -> bool:
    """An episode that stopped: ``success`` and ``flipped`` both false, ``physics_failure`` not true."""
    return not row["success"] and not row["flipped"] and not row.get("physics_failure")


def chunk_rows(out_dir: Path) -> dict[tuple[str, str], list[dict]]:
    """Every episode row of a matrix run folder's chunks, by (controller, cell name), in seed order."""
    rows: dict[tuple[str, str], list[dict]] = {}
    for path in sorted(Path(out_dir).glob("chunks/*/*/*.json"), key=lambda p: (str(p.parent), int(p.stem))):
        chunk = json.loads(path.read_text())
        rows.setdefault((chunk["controller"], chunk["cell"]), []).extend(chunk["results"])
    return rows


def _stops(rows: Sequence[dict]) -> dict:
    """The episodes that stopped: the time ran out short of the goal, with no tip-over and no diverged
    simulation (on ground beyond the robot, the outcome to want), and where each kind of ending came.

    A stop is ``success`` and ``flipped`` both false and ``physics_failure`` not true; None where the env
    says neither. ``mean_stop_climbed_fraction`` / ``mean_flip_climbed_fraction``: the mean share of the
    flight's height (of the way to the goal on a course) gained when the episode stopped / tipped over.
    """
    known = [r for r in rows if r.get("success") is not None and r.get("flipped") is not None]
    stopped = [r for r in known if is_stop(r)]
    flipped = [r for r in known if r["flipped"]]

    def where(group: list[dict]) -> float | None:
        values = [r["climbed_fraction"] for r in group if r.get("climbed_fraction") is not None]
        return float(np.mean(values)) if values else None

    directions = Counter(str(r.get("flip_direction")) for r in flipped)
    return {"stops": len(stopped) if known else None,
            "stop_ci95": list(wilson_interval(len(stopped), len(known))) if known else None,
            "mean_stop_climbed_fraction": where(stopped), "mean_flip_climbed_fraction": where(flipped),
            "flip_directions": dict(sorted(directions.items()))}


def _flips(count: int | None) -> str:
    return "flips n/a" if count is None else f"{count} flip{'' if count == 1 else 's'}"


def _flips_ci(r: dict) -> str:
    """The flips and their Wilson 95 % interval in percent: on ground no controller can cross, the figure."""
    ci = r.get("flip_ci95")
    return _flips(r["flips"]) + ("" if ci is None else f" [{100 * ci[0]:.1f}-{100 * ci[1]:.1f} %]")


def _entry(r: dict) -> str:
    if r["success_rate"] is None:
        return "n/a"
    lo, hi = r["success_ci95"]
    margin = "n/a" if r["min_stability_margin_deg"] is None else f"{r['min_stability_margin_deg']:.0f}"
    held = r.get("min_sustained_margin_deg")
    margin += "" if held is None else f" / {held:.0f}"
    ride = r.get("mean_comfort_av_mps2")
    ride = "" if ride is None else f" · a_v {ride:.2f} m/s^2"
    failed = r.get("physics_failures")
    failed = f" · **{failed} physics failure{'' if failed == 1 else 's'}**" if failed else ""
    stops = r.get("stops")
    stops = "" if stops is None else f" · {stops} stopped"
    return f"{r['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] · {_flips_ci(r)}{failed}{stops} · {margin} deg{ride}"


def markdown(report: dict) -> str:
    """The Markdown table of a report: rows cells, columns controllers."""
    spec = report["spec"]
    by = {(r["controller"], r["cell"]): r for r in report["results"]}
    lines = ["# Robustness matrix", "",
             f"{spec['episodes']} episodes per entry on seeds {spec['seed']}-{spec['seed'] + spec['episodes'] - 1} "
             "(the same in every entry). Entry: success rate [Wilson 95 % interval] · flips (tip-overs) "
             "[Wilson 95 %] · stopped (the time ran out short of the goal, no tip-over) · "
             "lowest stability margin over the episodes / lowest margin held for 1 s (deg) · mean ISO 2631-1 "
             "a_v at the seat (m/s^2); a cell whose simulation diverged says how often (physics failures, "
             "neither successes, flips nor stops).", "",
             "| cell | " + " | ".join(spec["controllers"]) + " |",
             "| --- |" + " --- |" * len(spec["controllers"])]
    for cell in spec["matrix"]:
        label = cell["label"].replace("|", "\\|")
        lines.append(f"| {label} | " + " | ".join(_entry(by[c, cell["name"]]) for c in spec["controllers"]) + " |")
    return "\n".join(lines) + "\n"


def heatmap(report: dict):
    """A matplotlib figure: success rate of each cell (rows) and controller (columns), annotated."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    spec = report["spec"]
    by = {(r["controller"], r["cell"]): r for r in report["results"]}
    ctrls, cells = spec["controllers"], spec["matrix"]
    rate = np.array([[np.nan if by[c, cell["name"]]["success_rate"] is None else by[c, cell["name"]]["success_rate"]
                      for c in ctrls] for cell in cells])
    # Wide enough for the longest cell label (about 0.075 in per character at the tick font size).
    label_in = 0.075 * max(len(cell["label"]) for cell in cells)
    fig = Figure(figsize=(2.0 + label_in + 1.6 * len(ctrls), 1.2 + 0.55 * len(cells)), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    image = ax.imshow(rate, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
    for i, cell in enumerate(cells):
        for j, c in enumerate(ctrls):
            r = by[c, cell["name"]]
            text = "n/a" if r["success_rate"] is None else f"{r['success_rate']:.2f}\n{_flips(r['flips'])}"
            # the colour map's ends are dark: black text there would not read
            dark = r["success_rate"] is not None and abs(r["success_rate"] - 0.5) > 0.3
            ax.text(j, i, text, ha="center", va="center", fontsize=8, color="white" if dark else "black")
    ax.set_xticks(range(len(ctrls)), ctrls)
    ax.set_yticks(range(len(cells)), [cell["label"] for cell in cells])
    ax.set_title(f"Success rate, {spec['episodes']} episodes per entry")
    fig.colorbar(image, ax=ax, label="success rate")
    return fig


def write_reports(out_dir: Path, report: dict) -> None:
    """``matrix.json``, ``matrix.md`` and ``matrix.png`` of a report in ``out_dir``.

    Raises:
        StorageError: A file cannot be written.
    """
    write_json_file(Path(out_dir) / "matrix.json", report, "robustness matrix")
    write_text(Path(out_dir) / "matrix.md", markdown(report), "robustness table")
    save_figure(heatmap(report), Path(out_dir) / "matrix.png")
