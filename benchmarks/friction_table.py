"""Why flippers matter: success of each reference controller on `standard` across friction.

Run: .venv/bin/python benchmarks/friction_table.py [--episodes 10]
Prints a Markdown table (success rate over seeded episodes 0..N-1) for docs/simulation.md ("Why flippers matter").
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from flipper_rl.control.evaluation import evaluate
from flipper_rl.control.reference import make_controller
from flipper_rl.sim.terrain.stairs import PRESETS

FRICTIONS = (0.55, 0.6, 0.65, 0.7, 0.8, 1.0)
CONTROLLERS = ("flat", "paper-posture", "random", "scripted")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    print("| friction | " + " | ".join(CONTROLLERS) + " |")
    print("|---|" + "---|" * len(CONTROLLERS))
    for mu in FRICTIONS:
        cells = []
        for name in CONTROLLERS:
            env_kwargs = {"terrain": replace(PRESETS["standard"], friction=mu)}
            summary, _ = evaluate(lambda s, n=name: make_controller(n, s), args.episodes, 0, env_kwargs,
                                  progress=False)
            cells.append(f"{summary['success_rate']:.1f}")
        print(f"| {mu} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
