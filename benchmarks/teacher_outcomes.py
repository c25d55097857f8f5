"""How a teacher-student run's teacher (or one of its students) fails: each failed episode's outcome on a
terrain (docs/results.md).

Run: .venv/bin/python benchmarks/teacher_outcomes.py RUN TERRAIN [--episodes 30] [--seed 0] [--env ENV_ID]
     [--snapshot evals/step_N.pt]

The teacher (the run's ``last.pt``, on the privileged state; with ``--snapshot``, that student snapshot of
the run instead, the camera policy) on ``--episodes`` seeded episodes of ``TERRAIN``
on the terrain's own env (``--env`` another one, for example ``flipper_rl/FlipperTerrain-v0`` for 400 steps
instead of the ascent's 150); prints the success and flip rates, then one line per failure: its seed, the
steps it ran, the share of the rise it climbed, whether it flipped and the flight's geometry.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from teacher_student import teacher_controller

from flipper_rl.agents.policies.load import load_controller, own_robot_kwargs
from flipper_rl.control.evaluation import evaluate
from flipper_rl.sim.terrain.catalogue import env_id_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("terrain")
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", default=None, help="Env id (default: the terrain's own).")
    parser.add_argument("--snapshot", default=None, help="A student snapshot, relative to RUN (default: the teacher).")
    args = parser.parse_args()
    controller = load_controller(str(args.run / args.snapshot)) if args.snapshot else teacher_controller(args.run)
    env_id = args.env or env_id_for(args.terrain)
    kwargs = {**controller.env_kwargs, **own_robot_kwargs(controller.policy), "terrain": args.terrain}
    summary, episodes = evaluate(lambda s, c=controller: c, args.episodes, args.seed, kwargs, progress=True,
                                 env_id=env_id)
    print(f"{env_id} {args.terrain}: success {summary['success_rate']:.2f}, flips {summary['flip_rate']:.2f}")
    for e in episodes:
        if not e.success:
            print(f"seed {e.seed}: {e.steps} steps, climbed {e.climbed_fraction:.2f}, flipped {e.flipped}, "
                  f"rise {e.rise_m:.3f} m, tread {e.tread_m:.3f} m, {e.num_steps} steps, friction {e.friction:.3f}")


if __name__ == "__main__":
    main()
