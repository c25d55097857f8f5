"""What posture does a controller hold? Mean and spread of its flipper commands on `standard`.

Run: .venv/bin/python benchmarks/posture.py POLICY [--episodes 10]
Answers whether a policy sits in the paper's local minimum (front +90 deg, rear -90 deg).
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

from flipper_rl import ENV_ID
from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import run_episode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("policy")
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    factory, needs = controller_factory(args.policy)
    env = gym.make(ENV_ID, **needs)
    actions: list[np.ndarray] = []
    results = [run_episode(env, factory(seed), seed, on_step=lambda obs, action, info: actions.append(action))
               for seed in range(args.episodes)]
    climbed = [r.climbed_fraction for r in results]
    env.close()
    deg = np.degrees(np.clip(np.array(actions), -1, 1) * np.pi / 2)
    print(json.dumps({
        "policy": args.policy, "episodes": args.episodes,
        "front_deg_mean": round(float(deg[:, 0].mean()), 1), "front_deg_std": round(float(deg[:, 0].std()), 1),
        "rear_deg_mean": round(float(deg[:, 1].mean()), 1), "rear_deg_std": round(float(deg[:, 1].std()), 1),
        "share_front_above_60": round(float((deg[:, 0] > 60).mean()), 3),
        "share_rear_below_-60": round(float((deg[:, 1] < -60).mean()), 3),
        "mean_climbed_fraction": round(float(np.mean(climbed)), 3),
    }))


if __name__ == "__main__":
    main()
