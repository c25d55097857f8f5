"""What the front camera sees as the chair rolls across a landing to the top edge of a descent, and what the
teacher does there: the measurement behind the recurrent camera student (``rdagger``, docs/carry-mixed.md)::

    .venv/bin/python benchmarks/edge_view.py --seeds 100004,100060,100102,100158,100185 --extra 100000:10 \\
        --out docs/guard/edge-view.json

On the ``carry-steered`` matrix's held-out mixed courses (the cell ``mixed-heldout_120kg_carry_steered``: its
passenger, levers, physics step and driver) the privileged teacher drives each seed's course. For every
descent (a flight down or a ramp down) it records, per control step while the chassis centre is within 1.5 m
before the edge and 0.2 m past it, the distance to the edge, the change since the step before of each row's
mean (over the image's width: the driver's turns shift it sideways) in the newest front depth frame
(34 rows), and the teacher's belt-speed action. The summary gives, per descent and over all of them, how
many rows changed by more than ``--still-m`` per step 1.2-0.6 m before the edge (the edge itself in view)
and in the last 0.3 m (every ray past the edge: a level floor below, whose image does not change as the
camera moves along it, but for the row where the rays pass from one tread below to the next), and the
teacher's speed action 0.6, 0.4, 0.2 and 0.05 m before the edge.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from flipper_rl.agents.policies.load import load_controller
from flipper_rl.experiments.robustness_cells import MATRICES

CELL = "mixed-heldout_120kg_carry_steered"
TEACHER = "docs/guard/carry-teacher-s0/best-500k.pt"


def seeds_of(text: str) -> list[int]:
    """``a,b,c`` or ``first:count`` (or both, comma-separated)."""
    out: list[int] = []
    for part in filter(None, text.split(",")):
        if ":" in part:
            first, count = (int(v) for v in part.split(":"))
            out.extend(range(first, first + count))
        else:
            out.append(int(part))
    return out


def trace(seed: int, still_m: float, robot: str | None = None) -> list[dict]:
    """Every descent of one course: the steps near its edge and the summary figures; ``robot`` replaces the
    cell's (a robot whose cameras differ: the teacher reads the privileged state, not the cameras)."""
    cell = {c.name: c for c in MATRICES["carry-steered"]}[CELL]
    kwargs = {**cell.env_kwargs, "privileged": True, "proprioception": True} | ({"robot": robot} if robot else {})
    env = gym.make(cell.env_id, terrain=cell.terrain, **kwargs)
    teacher = load_controller(TEACHER)
    teacher.reset(seed)
    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    descents = [f for f in u.stairs.features() if not f.up]
    rows: dict[int, list[tuple[float, float, float]]] = {i: [] for i in range(len(descents))}
    speed_index = u.layout.speed_index
    previous = obs["front_depth"][-1].copy()
    for _ in range(env.spec.max_episode_steps or 400):
        action = np.asarray(teacher.act(obs, u))
        x = float(u.data.qpos[0])
        frame = obs["front_depth"][-1]
        # each row's mean over its width (a turn of the driver's shifts the image sideways)
        change = np.abs(frame.mean(axis=1) - previous.mean(axis=1))
        for i, f in enumerate(descents):
            if -1.5 < x - f.x_start < 0.2:
                rows[i].append((x - f.x_start, change, float(action[speed_index])))
        previous = obs["front_depth"][-1].copy()
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    env.close()
    out = []
    for i, f in enumerate(descents):
        steps = rows[i]

        def changed(lo: float, hi: float, steps=steps) -> float | None:  # rows changed a step, lo <= x - edge < hi
            counts = [int((r[1] > still_m).sum()) for r in steps if lo <= r[0] < hi]
            return round(float(np.mean(counts)), 2) if counts else None

        def speed_at(d: float, steps=steps) -> float | None:
            near = [r for r in steps if abs(r[0] + d) < 0.03]
            return round(near[0][2], 3) if near else None

        out.append({"seed": seed, "descent": i, "kind": "ramp" if f.num_steps == 0 else "flight",
                    "rise_m": round(f.rise_m, 3), "reached_edge": bool(steps and steps[-1][0] > 0),
                    "rows_changed_per_step": {"1.2-0.6 m before": changed(-1.2, -0.6),
                                              "0.3-0 m before": changed(-0.3, 0.0)},
                    "teacher_speed_at_m": {str(d): speed_at(d) for d in (0.6, 0.4, 0.2, 0.05)},
                    "steps": [[round(a, 3), [round(float(v), 3) for v in b], round(c, 3)] for a, b, c in steps],
                    "episode_flipped": bool(info.get("flipped", False))})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", default="100004,100060,100102,100158,100185")
    parser.add_argument("--extra", default="100000:10", help="more seeds, first:count")
    parser.add_argument("--still-m", type=float, default=0.05, help="a row mean's change below this is none (m)")
    parser.add_argument("--robot", default=None, help="another robot than the cell's (its cameras)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    seeds = sorted(set(seeds_of(args.seeds) + seeds_of(args.extra)))
    descents = [d for s in tqdm(seeds, desc="edge view", unit="course") for d in trace(s, args.still_m, args.robot)]
    reached = [d for d in descents if d["reached_edge"]]

    def mean_of(key: str) -> float | None:
        values = [d["rows_changed_per_step"][key] for d in reached if d["rows_changed_per_step"][key] is not None]
        return round(float(np.mean(values)), 2) if values else None

    summary = {"cell": CELL, "robot": args.robot, "teacher": TEACHER, "seeds": seeds, "still_m": args.still_m,
               "descents_reached": len(reached), "image_rows": 34,
               "rows_changed_per_step": {k: mean_of(k) for k in ("1.2-0.6 m before", "0.3-0 m before")},
               "descents": descents}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "descents"}, indent=1))
    for d in reached:
        print(d["seed"], d["descent"], d["kind"], d["rise_m"], "rows changed", d["rows_changed_per_step"],
              "teacher speed", d["teacher_speed_at_m"])


if __name__ == "__main__":
    main()
