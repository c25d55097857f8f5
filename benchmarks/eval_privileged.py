"""A teacher that reads the simulator's state (``actor_privileged``) on the passenger chair, as ``eval`` cannot run it.

``flipper-rl eval`` refuses a policy that needs the ``privileged`` observation, on purpose: no robot has it.
A constrained teacher is still worth measuring against the scripted controller on the same seeds::

    .venv/bin/python benchmarks/eval_privileged.py --policy runs/carry-teacher_s0 --episodes 50 --seed 20000 \\
        --out docs/guard/carry-teacher-s0/eval-carry-heldout-120kg-50.json
    .venv/bin/flipper-rl eval --policy scripted --env flipper_rl/PassengerChair-v0 --terrain carry-heldout \\
        --robot tracked-chair-cushion --passenger-kg 120 --passenger-com-m 0.36 --episodes 50 --seed 20000 --json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import flipper_rl
from flipper_rl.agents.policies.load import load_controller
from flipper_rl.control.evaluation import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="A run directory or checkpoint of a privileged policy.")
    parser.add_argument("--terrain", default="carry-heldout")
    parser.add_argument("--passenger-kg", type=float, default=120.0)
    parser.add_argument("--passenger-com-m", type=float, default=0.36)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=20000)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    controller = load_controller(args.policy)
    env_kwargs = {**controller.env_kwargs, "privileged": True, "terrain": args.terrain,
                  "passenger_kg": args.passenger_kg, "passenger_com_above_seat_m": args.passenger_com_m}
    summary, _ = evaluate(lambda seed: controller, args.episodes, args.seed, env_kwargs, progress=True,
                          env_id=flipper_rl.PASSENGER_ENV_ID)
    line = json.dumps({"policy": args.policy, "env": flipper_rl.PASSENGER_ENV_ID, "terrain": args.terrain,
                       "passenger_kg": args.passenger_kg, **summary})
    if args.out is not None:
        args.out.write_text(line + "\n")
    print(line)


if __name__ == "__main__":
    main()
