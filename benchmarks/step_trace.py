"""Every step's outputs, for checking that a speed change moves no figure: one digest per episode.

For each of a few envs (terrains up, down and mixed, a seat-pitching chair with the seat and speed levers,
four flippers, full randomisation, the comfort reward) and seeded episodes of the scripted and the random
controller, a SHA-256 of every reset's and step's observation (array bytes), reward, flags and info (the
``repr`` of each value: every bit of a float), the seat's comfort figures included (``SeatComfort``, as
evaluation wraps the env). Run it on the code before and after a change and compare the files byte for
byte::

    PYTHONPATH=<before>/src .venv/bin/python benchmarks/step_trace.py --out /tmp/trace_before.json
    PYTHONPATH=<after>/src .venv/bin/python benchmarks/step_trace.py --out /tmp/trace_after.json
    cmp /tmp/trace_before.json /tmp/trace_after.json

Rates and floats are the machine's: compare two files from one machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json

import gymnasium as gym
import numpy as np

import flipper_rl
from flipper_rl.control.reference import make_controller
from flipper_rl.envs.seat_log import SeatComfort

ENVS = {
    "standard": {},
    "heldout": {"terrain": "heldout"},
    "down-cushion-120": {"terrain": "stairs-down-heldout", "robot": "tracked-chair-cushion", "passenger_kg": 120.0},
    "mixed": {"terrain": "mixed-heldout"},
    "chair-levers": {"terrain": "flights-heldout", "robot": "tracked-chair", "actions": ("flippers", "seat", "speed")},
    "four-flippers": {"terrain": "heldout", "robot": "b-free-four"},
    "randomized": {"terrain": "heldout", "randomization": "full:heldout"},
    "comfort-reward": {"terrain": "heldout", "robot": "tracked-chair-cushion", "reward": "comfort"},
}
"""The envs traced, by name: keywords of ``gym.make(flipper_rl.ENV_ID, ...)``."""
TWO_PAIRS_ONLY = ("chair-levers", "four-flippers")
"""Envs whose actions are more than the two flipper pairs: the scripted controller alone drives them."""


def _digest(obj, h) -> None:
    if isinstance(obj, dict):
        for key, value in obj.items():
            h.update(repr(key).encode())
            _digest(value, h)
    elif isinstance(obj, np.ndarray):
        h.update(f"{obj.dtype}{obj.shape}".encode() + obj.tobytes())
    elif isinstance(obj, (list, tuple)):
        for value in obj:
            _digest(value, h)
    else:
        h.update(repr(obj).encode())


def trace(kwargs: dict, controller: str, episodes: int) -> list[dict]:
    """Per episode: its steps, the digest of everything it returned and its last info's ``repr``."""
    env = SeatComfort(gym.make(flipper_rl.ENV_ID, **kwargs))
    out = []
    try:
        for seed in range(episodes):
            h = hashlib.sha256()
            obs, info = env.reset(seed=seed)
            _digest(obs, h)
            _digest(info, h)
            policy = make_controller(controller, seed)
            steps = 0
            while True:
                obs, reward, terminated, truncated, info = env.step(policy.act(obs, env.unwrapped))
                steps += 1
                _digest(obs, h)
                _digest(info, h)
                h.update(repr((reward, terminated, truncated)).encode())
                if terminated or truncated:
                    break
            out.append({"steps": steps, "sha256": h.hexdigest(), "last_info": repr(sorted(info.items()))})
    finally:
        env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="JSON file to write")
    parser.add_argument("--episodes", type=int, default=4, help="seeded episodes per env and controller")
    args = parser.parse_args()
    # the random controller acts on the two flipper pairs only
    result = {f"{name}/{controller}": trace(kwargs, controller, args.episodes)
              for name, kwargs in ENVS.items()
              for controller in (("scripted",) if name in TWO_PAIRS_ONLY else ("scripted", "random"))}
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(f"{sum(len(v) for v in result.values())} episodes, "
          f"{sum(e['steps'] for v in result.values() for e in v)} steps -> {args.out}")


if __name__ == "__main__":
    main()
