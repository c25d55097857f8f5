"""Score policies on flights of the *training* distribution (never held-out): a selection set.

Run: .venv/bin/python benchmarks/snapshots_on_train.py POLICY_OR_RUN_DIR ... [--episodes 40] [--seed 2000000]
A run directory stands for each of its evaluation snapshots (``evals/step_*.pt``); anything else
is what `flipper-rl eval --policy` takes. Prints success, mean sq gyro and time to goal per policy
on ``--episodes`` seeded episodes of `--terrain train` from ``--seed`` on (other seeds than the
training runs' own episodes and evaluations, which start at 0 and 1,000,000).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("policies", nargs="+")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=2_000_000)
    args = parser.parse_args()
    specs: list[str] = []
    for spec in args.policies:
        snaps = sorted((Path(spec) / "evals").glob("step_*.pt")) if Path(spec).is_dir() else []
        specs += [str(s) for s in snaps] or [spec]
    print("| policy | success | mean sq gyro | time to goal (s) |\n|---|---|---|---|")
    for spec in specs:
        factory, needs = controller_factory(spec)
        s, _ = evaluate(factory, args.episodes, args.seed, {**needs, "terrain": "train"}, progress=False)
        t = s["mean_time_to_goal_s"]
        print(f"| {spec} | {s['success_rate']:.2f} | {s['mean_sq_gyro']:.4f} | {'-' if t is None else f'{t:.1f}'} |",
              flush=True)


if __name__ == "__main__":
    main()
