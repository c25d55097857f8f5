"""The tip-over guard measured: a controller with and without it on the same seeds, per cell.

For each cell (terrain, passenger) it runs ``--episodes`` seeded episodes of the controller alone and
with :class:`~flipper_rl.control.guarded.GuardedController`, and reports flips and successes of both
(with Wilson 95 % intervals), how often the guard took over, and its false alarms: episodes where it
took over although the same seed without it did not tip over. Writes ``--out`` (JSON) and prints a
Markdown table::

    .venv/bin/python benchmarks/tip_guard.py --controller pretrained-passenger --episodes 200 \\
        --seed 5000 --out docs/guard/pretrained-passenger-200.json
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
from flipper_rl.experiments.robustness_report import wilson_interval
from flipper_rl.validation import with_needs

CELLS = (("stairs-down-heldout", 120.0, 0.36), ("heldout", 120.0, 0.36), ("mixed-heldout", 120.0, 0.36),
         ("stairs-down-heldout", 80.0, 0.25))
"""(terrain, passenger kg, its centre of mass above the seat): the passenger matrix's cells that tip."""


def cell_run(controller: str, robot: str, cell: tuple, episodes: int, seed: int, config: GuardConfig) -> dict:
    terrain, kg, com = cell
    env_id = flipper_rl.TERRAIN_ENV_ID
    factory, needs = controller_factory(controller, env_id, robot)
    env = gym.make(env_id, terrain=terrain, **with_needs(needs, {"robot": robot, "passenger_kg": kg,
                                                               "passenger_com_above_seat_m": com}))
    rows = []
    for s in tqdm(range(seed, seed + episodes), desc=f"{terrain} {kg:g} kg", unit="ep", file=sys.stderr):
        plain = run_episode(env, factory(s), s)
        guarded = GuardedController(factory(s), config)
        with_guard = run_episode(env, guarded, s)
        rows.append({"seed": s, "flipped": bool(plain.flipped), "success": bool(plain.success),
                     "guard_flipped": bool(with_guard.flipped), "guard_success": bool(with_guard.success),
                     "guard_steps": guarded.active_steps})
    env.close()
    out = {"terrain": terrain, "passenger_kg": kg, "episodes": episodes}
    for prefix, flip, succ in (("", "flipped", "success"), ("guard_", "guard_flipped", "guard_success")):
        n_flip, n_succ = sum(r[flip] for r in rows), sum(r[succ] for r in rows)
        out |= {f"{prefix}flips": n_flip, f"{prefix}flip_ci95": wilson_interval(n_flip, episodes),
                f"{prefix}successes": n_succ}
    out["interventions"] = sum(r["guard_steps"] > 0 for r in rows)
    out["false_alarms"] = sum(r["guard_steps"] > 0 and not r["flipped"] for r in rows)
    out["rows"] = rows
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="pretrained-passenger")
    parser.add_argument("--robot", default="tracked-chair")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--cells", type=int, nargs="*", default=None, help="Indices into CELLS (default all).")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    config = GuardConfig()
    cells = [CELLS[i] for i in args.cells] if args.cells is not None else list(CELLS)
    results = [cell_run(args.controller, args.robot, c, args.episodes, args.seed, config) for c in cells]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"controller": args.controller, "robot": args.robot, "seed": args.seed,
                                    "guard": dataclasses.asdict(config), "cells": results}, indent=1) + "\n")
    print("| cell | flips without | flips with guard | successes without / with | took over | false alarms |")
    print("|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['terrain']}, {r['passenger_kg']:g} kg | {r['flips']} / {r['episodes']} | {r['guard_flips']} | "
              f"{r['successes']} / {r['guard_successes']} | {r['interventions']} | {r['false_alarms']} |")


if __name__ == "__main__":
    main()
