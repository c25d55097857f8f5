"""Where the chair stops climbing: the scripted controller (and for steps the camera controller) on single
flights and steps around the edges of the ranges of the ground beyond the chair
(``src/flipper_rl/sim/terrain/beyond.py``, docs/carry-beyond.md)::

    .venv/bin/python benchmarks/beyond_limits.py --out docs/carry-beyond-limits.json

Every point runs ``--episodes`` seeds (0, 1, ...) on ``tracked-chair-cushion`` with every lever at the
1.25 ms step (the ``carry`` matrix's chair), with an 80 kg and a 120 kg passenger. A flight is given by
rise, tread and friction / tan(slope), a step by height and friction.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import gymnasium as gym

import flipper_rl
from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import evaluate_env
from flipper_rl.experiments.robustness_cells import CARRY_KWARGS, COMFORT_PASSENGERS
from flipper_rl.sim.terrain.beyond import high_step
from flipper_rl.sim.terrain.stairs import StairSpec
from flipper_rl.validation import with_needs

CAMERA = "docs/guard/carry-finetune-s0/policy-100k.pt"
"""The camera controller to be shipped (trained on ``flipper_rl/PassengerChair-v0``)."""
FLIGHTS = [(0.12, 0.35, 1.0), (0.12, 0.35, 1.1), (0.17, 0.29, 1.0), (0.17, 0.29, 1.05), (0.20, 0.25, 1.0),
           (0.20, 0.25, 1.05), (0.18, 0.1738, 1.1), (0.22, 0.2278, 1.1), (0.22, 0.1981, 1.1), (0.20, 0.168, 1.1),
           (0.22, 0.172, 1.1), (0.22, 0.17, 1.08), (0.24, 0.15, 1.2)]
"""(rise m, tread m, friction / tan(slope)): the slippery edge at 19, 30 and 39 deg, then 46-58 deg."""
STEPS = [(0.25, 0.95), (0.28, 0.75), (0.30, 0.55), (0.30, 0.75), (0.30, 0.95), (0.40, 0.65), (0.42, 0.75),
         (0.45, 0.75), (0.45, 0.95)]
"""(height m, friction) of single steps up."""


def _run(controller: str, terrain, kg: float, com: float, episodes: int) -> dict:
    env_id = flipper_rl.ENV_ID if isinstance(terrain, StairSpec) else flipper_rl.TERRAIN_ENV_ID
    factory, needs = controller_factory(controller, env_id, "tracked-chair-cushion")
    kwargs = {"robot": "tracked-chair-cushion", "passenger_kg": kg, "passenger_com_above_seat_m": com, **CARRY_KWARGS}
    env = gym.make(env_id, terrain=terrain, **with_needs(needs, kwargs, controller))
    try:
        _, results = evaluate_env(env, factory(0), episodes, 0)
    finally:
        env.close()
    return {"success": sum(bool(r.success) for r in results), "flips": sum(bool(r.flipped) for r in results),
            "episodes": episodes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    points = []
    for rise, tread, ratio in FLIGHTS:
        spec = StairSpec(rise_m=rise, tread_m=tread, friction=ratio * rise / tread)
        slope = math.degrees(math.atan2(rise, tread))
        for kg, com in COMFORT_PASSENGERS:
            points.append({"flight": {"rise_m": rise, "tread_m": tread, "slope_deg": round(slope, 1),
                                      "friction_ratio": ratio}, "kg": kg, "controller": "scripted",
                           **_run("scripted", spec, kg, com, args.episodes)})
            print(json.dumps(points[-1]), flush=True)
    for height, friction in STEPS:
        for controller in ("scripted", CAMERA):
            for kg, com in COMFORT_PASSENGERS:
                points.append({"step": {"height_m": height, "friction": friction}, "kg": kg, "controller": controller,
                               **_run(controller, high_step(height, friction), kg, com, args.episodes)})
                print(json.dumps(points[-1]), flush=True)
    if args.out is not None:
        args.out.write_text(json.dumps({"episodes_per_point": args.episodes, "points": points}, indent=1) + "\n")


if __name__ == "__main__":
    main()
