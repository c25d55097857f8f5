"""When did a run first reach the `standard` target? Evaluates its per-evaluation policy snapshots.

Run: .venv/bin/python benchmarks/time_to_target.py runs/NAME [--episodes 100] [--target 0.95]
For each snapshot in `runs/NAME/evals/` (in order) prints success and flip rate over seeded
episodes 0..N-1 on `standard`, with the env steps and wall-clock seconds the run had used by
then; stops at the first snapshot that meets the target (success >= target, no flips).
Works for every algorithm (the run skeleton writes a snapshot at every evaluation).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flipper_rl.agents.policies.load import load_controller, own_robot_kwargs
from flipper_rl.control.evaluation import evaluate
from flipper_rl.storage import EVALS, load_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--target", type=float, default=0.95)
    parser.add_argument("--terrain", default="standard")
    args = parser.parse_args()
    snapshots = sorted((args.run / EVALS).glob("step_*.pt"))
    if not snapshots:
        raise SystemExit(f"error: {args.run / EVALS} holds no snapshots")
    for path in snapshots:
        meta = load_checkpoint(path, require=("step", "wall_s"))
        controller = load_controller(str(path))
        env_kwargs = {"terrain": args.terrain, **controller.env_kwargs, **own_robot_kwargs(controller.policy)}
        summary, _ = evaluate(lambda s, c=controller: c, args.episodes, 0, env_kwargs, progress=False)
        row = {"snapshot": path.stem, "env_steps": meta["step"], "wall_s": round(meta["wall_s"], 1),
               "success_rate": summary["success_rate"], "flip_rate": summary["flip_rate"],
               "mean_sq_gyro": round(summary["mean_sq_gyro"], 5)}
        print(json.dumps(row), flush=True)
        if summary["success_rate"] >= args.target and summary["flip_rate"] == 0:
            break


if __name__ == "__main__":
    main()
