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
from flipper_rl.policies import controller_factory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("policy")
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    factory, needs = controller_factory(args.policy)
    controller = factory(0)
    env = gym.make(ENV_ID, **needs)
    actions, climbed, x_final = [], [], []
    for seed in range(args.episodes):
        controller.reset(seed)
        obs, _ = env.reset(seed=seed)
        while True:
            action = controller.act(obs, env.unwrapped)
            actions.append(action)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        climbed.append(info["climbed_fraction"])
        x_final.append(info["x_m"])
    deg = np.degrees(np.clip(np.array(actions), -1, 1) * np.pi / 2)
    print(json.dumps({
        "policy": args.policy, "episodes": args.episodes,
        "front_deg_mean": round(float(deg[:, 0].mean()), 1), "front_deg_std": round(float(deg[:, 0].std()), 1),
        "rear_deg_mean": round(float(deg[:, 1].mean()), 1), "rear_deg_std": round(float(deg[:, 1].std()), 1),
        "share_front_above_60": round(float((deg[:, 0] > 60).mean()), 3),
        "share_rear_below_-60": round(float((deg[:, 1] < -60).mean()), 3),
        "mean_climbed_fraction": round(float(np.mean(climbed)), 3),
        "mean_final_x_m": round(float(np.mean(x_final)), 2),
    }))


if __name__ == "__main__":
    main()
