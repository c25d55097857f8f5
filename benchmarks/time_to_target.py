"""When did a `climb` run first reach the `standard` target? Evaluates its per-round checkpoints.

Run: .venv/bin/python benchmarks/time_to_target.py runs/NAME [--episodes 100] [--target 0.95]
For each round (in order) prints success and flip rate over seeded episodes 0..N-1 on `standard`,
with the env steps and wall-clock seconds the run had used by then; stops at the first round that
meets the target (success >= target, no flips).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flipper_rl.evaluation import evaluate
from flipper_rl.policies import load_controller
from flipper_rl.training.checkpoint import load_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--target", type=float, default=0.95)
    args = parser.parse_args()
    for path in sorted((args.run / "rounds").glob("round_*.pt")):
        state = load_checkpoint(path, require=("state",))["state"]
        controller = load_controller(str(path))
        summary, _ = evaluate(lambda s, c=controller: c, args.episodes, 0, controller.env_kwargs, progress=False)
        row = {"round": path.stem, "env_steps": state["env_steps"], "wall_s": round(state["wall_s"], 1),
               "success_rate": summary["success_rate"], "flip_rate": summary["flip_rate"],
               "mean_sq_gyro": round(summary["mean_sq_gyro"], 5)}
        print(json.dumps(row), flush=True)
        if summary["success_rate"] >= args.target and summary["flip_rate"] == 0:
            break


if __name__ == "__main__":
    main()
