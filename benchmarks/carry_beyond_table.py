"""The ``carry-beyond`` matrix (ground beyond the chair on purpose) episode by episode: per cell and
controller, how many went over, how many stopped, where, and on which of the cell's terrains
(docs/carry-beyond.md)::

    .venv/bin/python benchmarks/carry_beyond_table.py runs/robustness/carry-beyond-100

Reads the matrix's ``spec.json`` and chunks (every episode's outcome) and rebuilds each episode's terrain
by resetting the cell's env with the episode's seed (the draw the episode had: a chunk holds no step
height). Prints one Markdown table.
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from pathlib import Path

import gymnasium as gym

import flipper_rl  # noqa: F401  (registers the envs)
from flipper_rl.experiments.robustness_report import chunk_rows, is_stop, wilson_interval
from flipper_rl.sim.terrain.catalogue import env_id_for


def _terrains(cell: dict, seeds: list[int]) -> dict[int, object]:
    """Each seed's terrain in ``cell``, as the env drew it."""
    env = gym.make(env_id_for(cell["terrain"]), terrain=cell["terrain"], **cell["env_kwargs"])
    out = {}
    for seed in seeds:
        env.reset(seed=seed)
        out[seed] = env.unwrapped.stairs
    env.close()
    return out


def _figures(spec) -> tuple[str, float, str, float]:
    """What makes the terrain beyond the chair: a flight's slope and grip (friction / tan(slope)), a step's
    height and friction."""
    if hasattr(spec, "rise_m"):
        tan = spec.rise_m / spec.tread_m
        return "deg", math.degrees(math.atan(tan)), "x tan", spec.friction / tan
    return "m", spec.features()[0].rise_m, "friction", spec.friction


def _span(episodes: list[dict], terrains: dict, what: str = "terrain") -> str:
    if not episodes:
        return "-"
    if what == "climbed":
        values = [e["climbed_fraction"] for e in episodes]
        return f"{min(values):.2f}-{max(values):.2f}"
    figures = [_figures(terrains[e["seed"]]) for e in episodes]
    (unit_a, _, unit_b, _) = figures[0]
    a, b = [f[1] for f in figures], [f[3] for f in figures]
    digits = 0 if unit_a == "deg" else 2
    return f"{min(a):.{digits}f}-{max(a):.{digits}f} {unit_a}, {unit_b} {min(b):.2f}-{max(b):.2f}"


def rows(out_dir: Path) -> list[str]:
    """The table's lines: one per (cell, controller)."""
    spec = json.loads((out_dir / "spec.json").read_text())
    episodes = defaultdict(list, chunk_rows(out_dir))
    lines = ["| cell | controller | success | flips [95 % Wilson] | stopped | climbed when stopped | "
             "climbed when it went over | terrain of the stops | terrain of the flips |",
             "|---|---|---|---|---|---|---|---|---|"]
    for cell in spec["matrix"]:
        seeds = list(range(spec["seed"], spec["seed"] + spec["episodes"]))
        terrains = _terrains(cell, seeds)
        for controller in spec["controllers"]:
            rows_ = episodes[controller, cell["name"]]
            if [e["seed"] for e in rows_] != seeds:
                raise SystemExit(f"{out_dir}: {controller} on {cell['name']} is not finished; rerun the matrix")
            flips = [e for e in rows_ if e["flipped"]]
            stops = [e for e in rows_ if is_stop(e)]
            lo, hi = wilson_interval(len(flips), len(rows_))
            directions = "/".join(sorted({e["flip_direction"] for e in flips}))
            lines.append(
                f"| {cell['terrain']}, {cell['env_kwargs']['passenger_kg']:g} kg | {controller} | "
                f"{sum(bool(e['success']) for e in rows_)} | {len(flips)} [{100 * lo:.1f}-{100 * hi:.1f} %] | "
                f"{len(stops)} | {_span(stops, terrains, 'climbed')} | {_span(flips, terrains, 'climbed')}"
                f"{f' ({directions})' if flips else ''} | {_span(stops, terrains)} | {_span(flips, terrains)} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path, help="the matrix's --out folder (with its chunks)")
    print("\n".join(rows(parser.parse_args().out_dir)))


if __name__ == "__main__":
    main()
