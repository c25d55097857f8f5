"""``flipper-rl report SWEEP_DIR``: a finished (or partly finished) sweep as a Markdown table and a figure.

One row per run setting (the run directories ``NAME_sSEED`` grouped by name): how many seeds
are done, the final evaluation of each terrain it was scored on (mean over seeds, and the
lowest-highest seed), and the env steps and wall-clock at which its training evaluations
first reached a success rate of 0.95 (per seed; "-" if never), and each run's env steps and
wall-clock (mean over seeds, and the lowest-highest seed; time to goal over the episodes that
reached it, "-" if none did). The figure is the learning
curves of every group (:func:`~flipper_rl.experiments.curves.plot_curves`); a run that has not
evaluated yet is left out of it, and a line under the table names it.

A result file that cannot be read (a ``final_eval.json`` truncated or of another shape, a
``metrics.csv`` that is not text) is skipped with a one-line warning on stderr naming it: its run
counts as not done (or as not evaluated), and the rest of the sweep is tabulated.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from flipper_rl.experiments.curves import group_name, plot_curves
from flipper_rl.experiments.sweep_run import read_final_eval
from flipper_rl.training.logger import read_metrics

TARGET = 0.95
"""Success rate whose first crossing the table reports."""


def first_reach(metrics: dict[str, tuple[np.ndarray, np.ndarray]], target: float = TARGET
                ) -> tuple[float, float] | None:
    """(env steps, wall-clock s) of a run's first training evaluation at ``target`` success, or None.

    Args:
        metrics: The run's series, as :func:`~flipper_rl.training.logger.read_metrics` gives them.
        target: Success rate to reach.
    """
    if "eval/success_rate" not in metrics:
        return None
    steps, values = metrics["eval/success_rate"]
    hit = np.flatnonzero(values >= target)
    if not len(hit):
        return None
    step = float(steps[hit[0]])
    wall_steps, wall = metrics.get("perf/wall_s", (np.array([]), np.array([])))
    return step, float(np.interp(step, wall_steps, wall)) if len(wall) else float("nan")


def _spread(values: list[float], fmt: str) -> str:
    if not values:
        return "-"
    if len(values) == 1:
        return fmt.format(values[0])
    return f"{fmt.format(np.mean(values))} ({fmt.format(min(values))}-{fmt.format(max(values))})"


def print_warning(message: str) -> None:
    """The warning line of a result file skipped (stderr: the table on stdout stays a table)."""
    print(f"warning: {message}", file=sys.stderr)


def collect(sweep_dir: Path, warn: Callable[[str], None] = print_warning) -> dict[str, list[dict[str, Any]]]:
    """Every run directory of the sweep, grouped by setting: its final evaluation (or None), its
    first reach of the target (or None) and the metric keys it has logged (each log read once).

    A result file that cannot be read is passed over as if absent, with a ``warn`` line naming it.
    """
    groups: dict[str, list[dict[str, Any]]] = {}
    for run in sorted(p for p in Path(sweep_dir).iterdir()
                      if (p / "config.json").is_file() or (p / "sb3_config.json").is_file()):
        try:
            final = read_final_eval(run)
        except ValueError as exc:
            warn(f"{exc}; skipped: {run.name} counts as not done")
            final = None
        try:
            metrics = read_metrics(run) if (run / "metrics.csv").is_file() else {}
        except (OSError, ValueError) as exc:  # ValueError: UnicodeDecodeError of a file that is not text
            warn(f"{run / 'metrics.csv'}: cannot be read ({' '.join(str(exc).split())}); skipped: {run.name} "
                 "has no curve")
            metrics = {}
        groups.setdefault(group_name(run), []).append({"dir": run, "final": final, "reach": first_reach(metrics),
                                                       "logged": set(metrics)})
    return groups


def report(sweep_dir: Path | str, figure: Path | str | None = None) -> str:
    """The Markdown table (and the figure, if asked) of a sweep directory.

    Raises:
        ValueError: A directory with no run in it.
        FileNotFoundError: No directory there.
    """
    if not Path(sweep_dir).is_dir():
        raise FileNotFoundError(f"{sweep_dir}: no such directory")
    groups = collect(Path(sweep_dir))
    if not groups:
        raise ValueError(f"{sweep_dir} holds no run directory (none has a config.json)")
    terrains = sorted({t for runs in groups.values() for r in runs if r["final"] for t in r["final"]["eval"]})
    head = ["setting", "seeds done"]
    for t in terrains:
        head += [f"{t} success", f"{t} flips", f"{t} time (s)", f"{t} return", f"{t} sq gyro"]
    head += [f"steps to {TARGET}", f"wall-clock to {TARGET} (min)", "env steps", "run wall-clock (min)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, runs in groups.items():
        done = [r for r in runs if r["final"]]
        row = [name, f"{len(done)} / {len(runs)}"]
        for t in terrains:
            evals = [r["final"]["eval"][t] for r in done if t in r["final"]["eval"]]
            for key, fmt in (("success_rate", "{:.2f}"), ("flip_rate", "{:.2f}"), ("mean_time_to_goal_s", "{:.1f}"),
                             ("mean_return", "{:.1f}"), ("mean_sq_gyro", "{:.4f}")):
                row.append(_spread([e[key] for e in evals if e.get(key) is not None], fmt))
        reached = [r["reach"] for r in runs if r["reach"]]
        steps = ", ".join(f"{int(s)}" for s, _ in reached) if reached else "-"
        walls = ", ".join(f"{w / 60:.1f}" for _, w in reached) if reached else "-"
        row += [f"{steps} ({len(reached)}/{len(runs)} seeds)", walls,
                _spread([r["final"]["steps"] for r in done], "{:.0f}"),
                _spread([r["final"]["wall_s"] / 60 for r in done], "{:.0f}")]
        lines.append("| " + " | ".join(row) + " |")
    if figure is not None:
        lines += _figure(groups, figure)
    return "\n".join(lines)


def _figure(groups: dict[str, list[dict[str, Any]]], figure: Path | str) -> list[str]:
    """Draw the curves of every run that has logged an evaluation; a note on those left out.

    A partly finished sweep has runs that have not evaluated yet (just started, or started
    elsewhere): they are left out of the figure, never the reason for drawing none.
    """
    evaluated = {r["dir"]: r["logged"] for rs in groups.values() for r in rs
                 if any(k.startswith("eval/") for k in r["logged"])}
    left_out = sorted(r["dir"].name for rs in groups.values() for r in rs if r["dir"] not in evaluated)
    # the evaluation metrics every drawn run logs (a Pendulum run has no success rate)
    common = set.intersection(*evaluated.values()) if evaluated else set()
    metrics = [m for m in ("eval/success_rate", "eval/return") if m in common]
    if not metrics:
        return ["", "(no figure: no run has logged an evaluation yet)"]
    plot_curves(list(evaluated), figure, metrics)
    if not left_out:
        return []
    return ["", f"(not in the figure yet, no evaluation logged: {', '.join(left_out)})"]
