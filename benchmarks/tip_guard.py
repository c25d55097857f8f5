"""The tip-over guard measured: a controller with and without it on the same seeds, per cell.

For each cell (terrain, passenger) it runs ``--episodes`` seeded episodes of the controller alone and
with :class:`~flipper_rl.control.guarded.GuardedController`, and reports flips and successes of both
(with Wilson 95 % intervals), how often the guard took over, and its false alarms: episodes where it
took over although the same seed without it did not tip over. Writes ``--out`` (JSON) and prints a
Markdown table::

    .venv/bin/python benchmarks/tip_guard.py --controller pretrained-passenger --episodes 200 \\
        --seed 5000 --out docs/guard/pretrained-passenger-200.json

``--matrix NAME`` takes the cells of a robustness matrix instead (its env keywords: robot, passenger,
levers, physics step, randomisation), ``--only`` keeps those whose name holds one of the given strings,
and ``--guard FIELD=VALUE`` sets a :class:`~flipper_rl.deploy.guard.GuardConfig` field::

    .venv/bin/python benchmarks/tip_guard.py --controller pretrained-carry --matrix carry-beyond \\
        --only steep --guard reverse_fraction=0.5 --episodes 100 --seed 200000 --out /tmp/steep.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import gymnasium as gym
from tqdm import tqdm

import flipper_rl
from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import run_episode
from flipper_rl.control.guarded import GuardedController
from flipper_rl.deploy.guard import GuardConfig
from flipper_rl.experiments.robustness_cells import MATRICES, Cell
from flipper_rl.experiments.robustness_report import is_stop, wilson_interval
from flipper_rl.validation import with_needs

CELLS = (("stairs-down-heldout", 120.0, 0.36), ("heldout", 120.0, 0.36), ("mixed-heldout", 120.0, 0.36),
         ("stairs-down-heldout", 80.0, 0.25))
"""(terrain, passenger kg, its centre of mass above the seat): the passenger matrix's cells that tip."""


def as_cell(cell: tuple, robot: str) -> Cell:
    """One of :data:`CELLS` as a matrix cell on ``robot``."""
    terrain, kg, com = cell
    return Cell(f"{terrain}_{kg:g}kg", terrain, {"robot": robot, "passenger_kg": kg,
                                                 "passenger_com_above_seat_m": com})


def cell_run(controller: str, cell: Cell, episodes: int, seed: int, config: GuardConfig) -> dict:
    terrain, kg = cell.terrain, cell.env_kwargs.get("passenger_kg")
    env_id = flipper_rl.TERRAIN_ENV_ID if cell.env_id == flipper_rl.ENV_ID else cell.env_id
    factory, needs = controller_factory(controller, env_id, cell.env_kwargs.get("robot"))
    env = gym.make(env_id, terrain=terrain, **with_needs(needs, cell.env_kwargs))
    rows = []
    for s in tqdm(range(seed, seed + episodes), desc=f"{terrain} {kg:g} kg", unit="ep", file=sys.stderr):
        plain = run_episode(env, factory(s), s)
        guarded = GuardedController(factory(s), config)
        with_guard = run_episode(env, guarded, s)
        rows.append({"seed": s, "flipped": bool(plain.flipped), "success": bool(plain.success),
                     "guard_flipped": bool(with_guard.flipped), "guard_success": bool(with_guard.success),
                     "guard_steps": guarded.active_steps, "stopped": is_stop(dataclasses.asdict(plain)),
                     "guard_stopped": is_stop(dataclasses.asdict(with_guard))})
    env.close()
    out = {"cell": cell.name, "terrain": terrain, "passenger_kg": kg, "episodes": episodes}
    for prefix, flip, succ in (("", "flipped", "success"), ("guard_", "guard_flipped", "guard_success")):
        n_flip, n_succ = sum(r[flip] for r in rows), sum(r[succ] for r in rows)
        out |= {f"{prefix}flips": n_flip, f"{prefix}flip_ci95": wilson_interval(n_flip, episodes),
                f"{prefix}successes": n_succ, f"{prefix}stops": sum(r[f"{prefix}stopped"] for r in rows)}
    out["interventions"] = sum(r["guard_steps"] > 0 for r in rows)
    out["false_alarms"] = sum(r["guard_steps"] > 0 and not r["flipped"] for r in rows)
    out["rows"] = rows
    return out


def guard_config(settings: list[str]) -> GuardConfig:
    """A GuardConfig from ``FIELD=VALUE`` strings (numbers, or true/false for the switches)."""
    fields = {f.name: f.type for f in dataclasses.fields(GuardConfig)}
    values = {}
    for item in settings:
        name, sep, text = item.partition("=")
        if not sep or name not in fields:
            raise SystemExit(f"--guard {item!r}: expected FIELD=VALUE with FIELD one of {', '.join(fields)}")
        if fields[name] in (bool, "bool"):
            if text.lower() not in ("true", "false"):
                raise SystemExit(f"--guard {item!r}: {name} is true or false")
            values[name] = text.lower() == "true"
        else:
            try:
                values[name] = float(text)
            except ValueError:
                raise SystemExit(f"--guard {item!r}: {name} is a number") from None
    return GuardConfig(**values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="pretrained-passenger")
    parser.add_argument("--robot", default="tracked-chair")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--cells", type=int, nargs="*", default=None, help="Indices into CELLS (default all).")
    parser.add_argument("--matrix", choices=sorted(MATRICES), default=None,
                        help="Take the cells of this robustness matrix instead of CELLS (--robot is then unused).")
    parser.add_argument("--only", nargs="*", default=None,
                        help="Keep the matrix's cells whose name holds one of these.")
    parser.add_argument("--guard", nargs="*", default=[], metavar="FIELD=VALUE", help="GuardConfig fields.")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    config = guard_config(args.guard)
    if args.matrix is not None:
        cells = [c for c in MATRICES[args.matrix] if args.only is None or any(o in c.name for o in args.only)]
        if not cells:
            parser.error(f"--only {args.only} keeps none of {[c.name for c in MATRICES[args.matrix]]}")
    else:
        chosen = [CELLS[i] for i in args.cells] if args.cells is not None else list(CELLS)
        cells = [as_cell(c, args.robot) for c in chosen]
    results = [cell_run(args.controller, c, args.episodes, args.seed, config) for c in cells]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"controller": args.controller, "robot": args.robot, "seed": args.seed,
                                    "guard": dataclasses.asdict(config), "cells": results}, indent=1) + "\n")
    print("| cell | flips without | flips with guard | successes without / with | stopped without / with "
          "| took over | false alarms |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['cell']} | {r['flips']} / {r['episodes']} | {r['guard_flips']} | "
              f"{r['successes']} / {r['guard_successes']} | {r['stops']} / {r['guard_stops']} | "
              f"{r['interventions']} | {r['false_alarms']} |")


if __name__ == "__main__":
    main()
