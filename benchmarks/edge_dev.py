"""The edge governor's zone on development courses, before any evaluation (docs/guard.md).

Run: .venv/bin/python benchmarks/edge_dev.py --before 0.2 --after 0.4 [--controller pretrained-carry]
     [--out docs/guard/edge-dev/0.2_0.4.json]      (--before -1: the controller alone)

Two sets, both on the `carry-mixed-steered` matrix's cells (held-out mixed courses, the driver steering):
the 8 courses on which ``pretrained-carry`` tipped over in that matrix at seeds 100000-100199 (the ones
docs/carry-mixed.md traced; they show whether the governor keeps the chair upright where it matters) and 20
ordinary courses at 120 kg, seeds 700000-700019 (what it costs: the steps to the goal and any goal it
loses). Prints one line; writes every episode's outcome to ``--out``.
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

import gymnasium as gym

from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.edge_governed import EdgeGovernedController
from flipper_rl.control.evaluation import evaluate_env
from flipper_rl.deploy.edge import EdgeConfig
from flipper_rl.experiments.robustness import with_needs
from flipper_rl.experiments.robustness_cells import MATRICES

FLIP_COURSES = ((100004, 120), (100060, 120), (100102, 100), (100102, 120), (100158, 100), (100158, 120),
                (100185, 100), (100185, 120))
"""(seed, passenger kg) of ``pretrained-carry``'s 8 tip-overs on ``carry-mixed-steered`` (seeds 100000-100199)."""
ORDINARY = (700000, 20, 120)
"""First seed, episodes and passenger kg of the ordinary courses."""


@functools.cache
def _cell_and_factory(controller: str, kg: int):
    """The matrix's held-out mixed cell at ``kg`` and the controller's factory for it (loaded once)."""
    cell = next(c for c in MATRICES["carry-mixed-steered"] if c.name == f"mixed-heldout_{kg}kg_carry_steered")
    return cell, *controller_factory(controller, cell.env_id, cell.env_kwargs.get("robot"))


def run(controller: str, config: EdgeConfig | None, seed: int, kg: int, episodes: int = 1) -> list:
    cell, factory, needs = _cell_and_factory(controller, kg)
    env = gym.make(cell.env_id, terrain=cell.terrain, **with_needs(needs, cell.env_kwargs, cell.name))
    try:
        inner = factory(seed)
        _, results = evaluate_env(env, inner if config is None else EdgeGovernedController(inner, config),
                                  episodes, seed)
    finally:
        env.close()
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=float, required=True, help="slow_before_m (< 0: no governor).")
    parser.add_argument("--after", type=float, default=0.4, help="slow_after_m.")
    parser.add_argument("--controller", default="pretrained-carry")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    config = None if args.before < 0 else EdgeConfig(slow_before_m=args.before, slow_after_m=args.after)
    flips = [(seed, kg, run(args.controller, config, seed, kg)[0]) for seed, kg in FLIP_COURSES]
    first, n, kg = ORDINARY
    ordinary = run(args.controller, config, first, kg, n)
    reached = [r for r in ordinary if r.success]
    line = (f"zone {'none' if config is None else f'{args.before} m before, {args.after} m after'}: the 8 courses: "
            f"{sum(r.success for *_, r in flips)} reached, {sum(r.flipped for *_, r in flips)} tipped over; "
            f"{n} ordinary: {len(reached)} reached, {sum(r.flipped for r in ordinary)} tipped over, "
            f"{sum(r.steps for r in reached) / max(len(reached), 1):.1f} steps to the goal on average")
    print(line)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({
            "summary": line, "before_m": args.before, "after_m": args.after, "controller": args.controller,
            "flip_courses": [{"seed": s, "kg": k, "success": r.success, "flipped": r.flipped, "steps": r.steps}
                             for s, k, r in flips],
            "ordinary": [{"seed": r.seed, "success": r.success, "flipped": r.flipped, "steps": r.steps}
                         for r in ordinary]}, indent=1) + "\n")


if __name__ == "__main__":
    main()
