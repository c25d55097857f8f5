"""Controllers of the chair that carries a person on the same held-out episodes: the scripted one, a teacher
that reads the simulator's state (``actor_privileged``, which ``flipper-rl eval`` refuses on purpose: no robot
has it) and camera students, with every tip-over, every stop and the 95 % Wilson interval of the flip rate::

    .venv/bin/python benchmarks/carry_eval.py --controllers scripted,docs/guard/carry-teacher-s0/best-500k.pt \\
        --episodes 200 --seed 40000 --out docs/guard/carry-eval-120kg-40000.json

Each controller runs ``flipper_rl/PassengerChair-v0`` on ``--terrain`` (held-out flights up, flights down and
mixed courses) with the passenger fixed (120 kg, centre of mass 0.36 m above the seat: the heaviest cell) at
the env's 1.25 ms physics step, on seeds ``--seed`` .. ``--seed + episodes - 1``. A privileged policy gets the
``privileged`` observation; nothing else changes between controllers.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from tqdm import tqdm

import flipper_rl
from flipper_rl.agents.policies.load import load_controller, own_robot_kwargs
from flipper_rl.control.evaluation import evaluate
from flipper_rl.control.reference import REFERENCE_CONTROLLERS, make_controller
from flipper_rl.experiments.robustness_report import wilson_interval


def run(name: str, args: argparse.Namespace) -> dict:
    """One controller's summary, its flips and stops by seed and terrain kind."""
    if name in REFERENCE_CONTROLLERS:
        controller, extra = make_controller(name, args.seed), {}
    else:
        controller = load_controller(name)
        reads = {k.name for k in controller.policy.spec.keys}
        extra = {**controller.env_kwargs, **own_robot_kwargs(controller.policy),
                 **({"privileged": True} if "privileged" in reads else {})}
    env_kwargs = {**extra, "terrain": args.terrain, "passenger_kg": args.passenger_kg,
                  "passenger_com_above_seat_m": args.passenger_com_m}
    summary, episodes = evaluate(lambda seed: controller, args.episodes, args.seed, env_kwargs, progress=True,
                                 env_id=flipper_rl.PASSENGER_ENV_ID)
    flips = [e for e in episodes if e.flipped]
    stops = [e for e in episodes if not e.success and not e.flipped and not e.physics_failure]
    low, high = wilson_interval(len(flips), len(episodes))
    return {"controller": name, **summary, "flips": len(flips), "flip_rate_wilson95": [low, high],
            "episodes_by_kind": dict(Counter(e.terrain_kind for e in episodes)),
            "flipped": [{"seed": e.seed, "kind": e.terrain_kind, "direction": e.flip_direction} for e in flips],
            "stopped": [{"seed": e.seed, "kind": e.terrain_kind, "climbed": round(e.climbed_fraction, 3)}
                        for e in stops]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", required=True,
                        help="Comma-separated: reference controllers, shipped names, runs or checkpoints.")
    parser.add_argument("--terrain", default="carry-heldout")
    parser.add_argument("--passenger-kg", type=float, default=120.0)
    parser.add_argument("--passenger-com-m", type=float, default=0.36)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=40000)
    parser.add_argument("--out", type=Path, default=None, help="JSON file: one entry per controller.")
    args = parser.parse_args()
    rows = [run(name, args) for name in tqdm(args.controllers.split(","), desc="controllers", unit="ctrl")]
    record = {"env": flipper_rl.PASSENGER_ENV_ID, "terrain": args.terrain, "passenger_kg": args.passenger_kg,
              "passenger_com_above_seat_m": args.passenger_com_m, "episodes": args.episodes,
              "seeds": [args.seed, args.seed + args.episodes - 1], "controllers": rows}
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1) + "\n")
    for r in rows:
        lo, hi = r["flip_rate_wilson95"]
        print(f"{r['controller']}: success {r['success_rate']:.3f}, flips {r['flips']}/{r['episodes']} "
              f"[{100 * lo:.1f}-{100 * hi:.1f} %], stopped {len(r['stopped'])}, time to goal "
              f"{r['mean_time_to_goal_s']:.1f} s, seat a_v {r['mean_comfort_av_mps2']:.2f}")


if __name__ == "__main__":
    main()
