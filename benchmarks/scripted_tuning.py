"""How smooth can a controller that reads the true state get? A seeded random search over the
scripted controller's ascent parameters, minimising the swing on flights of the training split.

Run: .venv/bin/python benchmarks/scripted_tuning.py [--candidates 40] [--episodes 16] [--seed 0]
     [--heldout-episodes 100] [--out docs/scripted_tuning.json]

Why: issue 8's fine-tuning target asks for a held-out swing of at most 0.8x the scripted
controller's. This bounds what is reachable on this robot: if no setting of the scripted
controller's own ascent phases (approach, mounting margin, rear angle on the flight, front angle
at the crest) swings much less than its defaults, a learned controller 20 % smoother than the
scripted one has to find a different way up, not a better-tuned version of the same one.

Protocol: every candidate (the defaults first, then ``--candidates`` uniform draws from the ranges
below, from ``--seed``) climbs the same ``--episodes`` training flights (seeds 3,000,000+, never
held-out, other seeds than every training run's); a candidate that fails one is out. The best by
mean sq gyro and the defaults are then scored on ``--heldout-episodes`` held-out episodes (seeds
0-99, as every table). A plain random search, not CMA-ES: four bounded parameters, a noisy score
and a few dozen evaluations are where random search is as good as anything, and it adds no
dependency.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from flipper_rl.control.evaluation import evaluate
from flipper_rl.control.reference import ScriptedController

RANGES_DEG = {  # ascent parameters of ScriptedController and the box searched
    "approach_deg": (0.0, 60.0),
    "mount_margin_deg": (0.0, 20.0),
    "climb_rear_deg": (-30.0, 10.0),
    "crest_deg": (20.0, 90.0),
}
TRAIN_SEED = 3_000_000


def score(params: dict[str, float], episodes: int, seed: int, terrain: str) -> dict:
    """Success, mean sq gyro and time to goal of the scripted controller with ``params``."""
    summary, _ = evaluate(lambda _s: ScriptedController(**params), episodes, seed, {"terrain": terrain},
                          progress=False)
    return {k: summary[k] for k in ("success_rate", "flip_rate", "mean_sq_gyro", "mean_time_to_goal_s")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--candidates", type=int, default=40)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--heldout-episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    for name in ("candidates", "episodes", "heldout_episodes"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')}={getattr(args, name)}; allowed: a whole number >= 1")

    defaults = {f.name: f.default for f in dataclasses.fields(ScriptedController) if f.name in RANGES_DEG}
    rng = np.random.default_rng(args.seed)
    candidates = [defaults] + [{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in RANGES_DEG.items()}
                               for _ in range(args.candidates)]
    rows = []
    bar = tqdm(candidates, desc="candidates", unit="cand")
    for params in bar:
        rows.append({"params": params, "train": score(params, args.episodes, TRAIN_SEED, "train")})
        ok = [r for r in rows if r["train"]["success_rate"] == 1.0]
        if ok:
            bar.set_postfix(best=f"{min(r['train']['mean_sq_gyro'] for r in ok):.4f}")
    climbing = [r for r in rows if r["train"]["success_rate"] == 1.0]
    best = min(climbing, key=lambda r: r["train"]["mean_sq_gyro"])
    result = {
        "command": "benchmarks/scripted_tuning.py " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if k != "out"),
        "ranges_deg": RANGES_DEG, "train_seed": TRAIN_SEED,
        "candidates": rows,
        "defaults_heldout": score(defaults, args.heldout_episodes, 0, "heldout"),
        "best": best,
        "best_heldout": score(best["params"], args.heldout_episodes, 0, "heldout"),
    }
    d_train, b_train = rows[0]["train"]["mean_sq_gyro"], best["train"]["mean_sq_gyro"]
    d_held, b_held = result["defaults_heldout"]["mean_sq_gyro"], result["best_heldout"]["mean_sq_gyro"]
    print(f"climbing candidates: {len(climbing)} of {len(rows)}")
    print(f"best: {json.dumps({k: round(v, 1) for k, v in best['params'].items()})}")
    print(f"train flights: defaults {d_train:.4f}, best {b_train:.4f} ({b_train / d_train:.2f}x)")
    print(f"held-out: defaults {d_held:.4f}, best {b_held:.4f} ({b_held / d_held:.2f}x), "
          f"success {result['best_heldout']['success_rate']:.2f}")
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
