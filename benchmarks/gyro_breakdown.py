"""Where a controller's swing comes from: per-episode sq gyro, and what the flippers do at the worst step.

Run: .venv/bin/python benchmarks/gyro_breakdown.py NAME=POLICY ... [--terrain heldout] [--episodes 100]
     [--out docs/gyro_breakdown.json]
POLICY is what `flipper-rl eval --policy` takes. The same seeded episodes for every controller
(seeds 0..N-1, the flights of `flipper-rl eval --terrain T`). Prints, per controller: the mean
and median of the episodes' mean sq gyro, the share of all the swing (sum over steps) carried by
the worst tenth of the episodes, and for those episodes where in the flight the worst step falls
(the height reached, as a share of the flight's) and the front flipper angle there; and the swing
by phase: the approach (no height gained yet: climbed fraction below APPROACH_BELOW, flat ground
and the first contact) against the rest (on the flight and at the top). The approach's share
bounds what any climb could save: a controller with no swing at all once it leaves the ground
floor would still carry the approach's.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

from flipper_rl import ENV_ID
from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import run_episode

APPROACH_BELOW = 0.02
"""Climbed fraction below which a step counts as the approach (the height still at the start)."""


def breakdown(policy: str, terrain: str, episodes: int) -> dict:
    """Per-episode swing of one controller on ``episodes`` seeded episodes of ``terrain``."""
    make, needs = controller_factory(policy)
    env = gym.make(ENV_ID, **{**needs, "terrain": terrain})
    rows = []
    try:
        for seed in range(episodes):
            steps: list[tuple[float, float, float]] = []  # (sq gyro, climbed fraction, front flipper rad)
            result = run_episode(env, make(seed), seed, on_step=lambda obs, action, info, steps=steps: steps.append(
                (info["sq_gyro"], info["climbed_fraction"], float(np.ravel(info["flipper_angles_rad"])[0]))))
            worst = max(range(len(steps)), key=lambda i: steps[i][0])
            rows.append({"seed": seed, "success": result.success, "mean_sq_gyro": result.mean_sq_gyro,
                         "sum_sq_gyro": sum(s[0] for s in steps), "num_steps_run": len(steps), "rise_m": result.rise_m,
                         "num_steps": result.num_steps, "tread_m": result.tread_m,
                         "worst_step_climbed": steps[worst][1], "worst_step_front_deg": np.degrees(steps[worst][2]),
                         "approach_steps": sum(s[1] < APPROACH_BELOW for s in steps),
                         "approach_sum_sq_gyro": sum(s[0] for s in steps if s[1] < APPROACH_BELOW)})
    finally:
        env.close()
    means = np.array([r["mean_sq_gyro"] for r in rows])
    sums = np.array([r["sum_sq_gyro"] for r in rows])
    worst_tenth = np.argsort(sums)[::-1][: max(1, episodes // 10)]
    # per-step means over all episodes' steps of each phase, and the approach's part of the mean
    all_steps = sum(r["num_steps_run"] for r in rows)
    approach_steps = sum(r["approach_steps"] for r in rows)
    approach_sum = sum(r["approach_sum_sq_gyro"] for r in rows)
    return {
        "policy": policy, "terrain": terrain, "episodes": episodes,
        "success_rate": float(np.mean([bool(r["success"]) for r in rows])),
        "mean_sq_gyro": float(means.mean()), "median_sq_gyro": float(np.median(means)),
        "worst_tenth_share": float(sums[worst_tenth].sum() / sums.sum()),
        "worst_tenth_seeds": [int(rows[i]["seed"]) for i in worst_tenth],
        "worst_tenth_worst_step_climbed": float(np.mean([rows[i]["worst_step_climbed"] for i in worst_tenth])),
        "worst_tenth_front_deg_at_worst_step": float(np.mean([rows[i]["worst_step_front_deg"] for i in worst_tenth])),
        "corr_mean_sq_gyro_rise": float(np.corrcoef(means, [r["rise_m"] for r in rows])[0, 1]),
        "corr_mean_sq_gyro_num_steps": float(np.corrcoef(means, [r["num_steps"] for r in rows])[0, 1]),
        "approach_share_of_steps": _ratio(approach_steps, all_steps),
        "approach_sq_gyro_per_step": _ratio(approach_sum, approach_steps),
        "rest_sq_gyro_per_step": _ratio(sums.sum() - approach_sum, all_steps - approach_steps),
        "approach_part_of_mean_sq_gyro": float(np.mean([r["approach_sum_sq_gyro"] / r["num_steps_run"] for r in rows])),
        "per_episode": rows,
    }


def _ratio(num: float, den: float) -> float | None:
    return float(num / den) if den else None


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("policies", nargs="+", help="NAME=POLICY pairs (or a bare policy name)")
    parser.add_argument("--terrain", default="heldout")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    if args.episodes < 10:
        parser.error(f"--episodes {args.episodes}: allowed: 10 or more (the worst tenth needs one episode)")
    results = json.loads(args.out.read_text()) if args.out and args.out.exists() else {}
    print(f"{args.episodes} episodes of --terrain {args.terrain}\n")
    print("| controller | success | mean sq gyro | median sq gyro | worst tenth's share of the swing "
          "| worst step at (share of the height) | front flipper there (deg) | corr. with rise | corr. with steps "
          "| approach: share of steps | approach sq gyro per step | rest per step | approach's part of the mean |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for pair in args.policies:
        name, _, policy = pair.partition("=")
        r = breakdown(policy or name, args.terrain, args.episodes)
        results[name] = r
        print(f"| {name} | {r['success_rate']:.2f} | {r['mean_sq_gyro']:.4f} | {r['median_sq_gyro']:.4f} | "
              f"{r['worst_tenth_share']:.2f} | {r['worst_tenth_worst_step_climbed']:.2f} | "
              f"{r['worst_tenth_front_deg_at_worst_step']:+.0f} | {r['corr_mean_sq_gyro_rise']:+.2f} | "
              f"{r['corr_mean_sq_gyro_num_steps']:+.2f} | {r['approach_share_of_steps']:.2f} | "
              f"{_fmt(r['approach_sq_gyro_per_step'])} | {_fmt(r['rest_sq_gyro_per_step'])} | "
              f"{r['approach_part_of_mean_sq_gyro']:.4f} |", flush=True)
        if args.out:
            args.out.write_text(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    main()
