"""Wall-clock to a climbing camera policy with teacher-student training from scratch (issue 22, targets 1, 2).

Run: .venv/bin/python benchmarks/teacher_student.py --seeds 0 1 2 --out runs/teacher_student
     [--preset teacher-student] [--target flights|multi] [--episodes 100] [--set NAME=VALUE ...]
     [--json docs/runs/teacher_student/result.json] [--no-teacher]

For each seed: trains ``flipper-rl train --preset PRESET --seed S`` into ``OUT/seed_S`` (a finished run is
kept, an unfinished one, or one asked for more student rounds, resumed), one seed after the other so
that each has the machine to itself.
Then walks the student's snapshots (one per DAgger round, ``evals/step_*.pt``) in order as the run chose
its ``best.pt``: each snapshot that became the run's best by its own in-run evaluations
(:func:`~flipper_rl.training.evaluation.snapshot_key`) is scored on ``--episodes`` seeded episodes of the
target's terrains, and the first of them that meets the target is reported with the env steps and the
wall-clock the run had used by then (both phases: the teacher's steps count): from that moment the run's
``best.pt`` is at the target (before 2026-12-25 the first snapshot at the target was reported, whether
the run kept it or not). ``--target flights`` (target 1): ``standard`` success >= 0.95 with no flips, held-out
flights (``heldout``) >= 0.90. ``--target multi`` (target 2): held-out mixed courses >= 0.90 and each
kind's held-out terrain >= 0.95; a snapshot's terrains are evaluated in that order and the rest skipped
once one misses (their entries say so). The teacher (from ``last.pt``, on the privileged state) is
evaluated on the same episodes, for what the student could copy, and so is the snapshot the run kept as
its best (``best.pt``, what a user takes: ``kept_best``). The training clock is the run's own (``wall_s``),
the evaluations here are not in it.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from flipper_rl.agents.algorithms.distil import Distil
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.policies.actor import PolicyController
from flipper_rl.agents.policies.load import load_controller, own_robot_kwargs
from flipper_rl.control.evaluation import evaluate
from flipper_rl.sim.terrain.catalogue import env_id_for
from flipper_rl.storage import BEST, EVALS, LAST, SUMMARY, load_checkpoint
from flipper_rl.training.config import RunConfig, make_config
from flipper_rl.training.envs import make_env
from flipper_rl.training.evaluation import snapshot_key
from flipper_rl.training.logger import CSV_NAME
from flipper_rl.training.run import train

TARGETS = {  # name -> (terrain, least success, no flips allowed), evaluated in this order
    "flights": (("standard", 0.95, True), ("heldout", 0.90, False)),
    "multi": (("mixed-heldout", 0.90, False), ("heldout", 0.95, False), ("stairs-down-heldout", 0.95, False),
              ("curb-heldout", 0.95, False), ("ramp-heldout", 0.95, False)),
}
SKIP_AFTER_MISS = {"flights": False, "multi": True}
"""Whether a snapshot's later terrains are skipped once one misses (five terrains of 100 episodes each)."""


def hand_over(run: Path) -> dict | None:
    """Where the run switched to the student: the teacher's env steps (``train/teacher_steps``, logged in
    the student's phase; older runs: the last log row of the teacher's phase, within ``log_every``) and
    the seconds from the run's first log row to that row (the CSV's wall time)."""
    rows = []
    with open(run / CSV_NAME, newline="") as f:
        for step, key, value, wall in list(csv.reader(f))[1:]:
            rows.append((int(step), key, float(value), float(wall)))
    exact = [(v, w) for _, k, v, w in rows if k == "train/teacher_steps" and v > 0]
    teacher = [(s, w) for s, k, v, w in rows if k == "train/phase" and v == 0.0]
    if not teacher:
        return None
    step, wall = (int(exact[0][0]), exact[0][1]) if exact else teacher[-1]
    return {"env_steps": step, "exact": bool(exact), "wall_s_since_first_log": round(wall - rows[0][3], 1)}


def _on(controller, terrain: str, episodes: int) -> dict:
    env_kwargs = {**controller.env_kwargs, **own_robot_kwargs(controller.policy), "terrain": terrain}
    summary, _ = evaluate(lambda s, c=controller: c, episodes, 0, env_kwargs, progress=False,
                          env_id=env_id_for(terrain))
    return {"success_rate": summary["success_rate"], "flip_rate": summary["flip_rate"],
            "mean_sq_gyro": round(summary["mean_sq_gyro"], 5)}


def evaluate_snapshot(path: Path, episodes: int, target: str = "flights") -> dict:
    meta = load_checkpoint(path, require=("step", "wall_s"))
    controller = load_controller(str(path))
    row = {"snapshot": path.stem, "env_steps": meta["step"], "wall_s": round(meta["wall_s"], 1), "met": True}
    for terrain, least, no_flips in TARGETS[target]:
        if not row["met"] and SKIP_AFTER_MISS[target]:
            row[terrain] = "skipped: an earlier terrain missed"
            continue
        row[terrain] = _on(controller, terrain, episodes)
        row["met"] = row["met"] and row[terrain]["success_rate"] >= least and not (
            no_flips and row[terrain]["flip_rate"] > 0)
    return row


def teacher_controller(run: Path) -> PolicyController:
    """The run's teacher (its actor from ``last.pt``) as a controller; it needs ``privileged=True``."""
    ckpt = load_checkpoint(run / LAST, require=("agent", "config"))
    cfg = RunConfig.from_json(ckpt["config"])
    env = make_env(cfg.env)
    agent = Distil(cfg.agent, ObsSpec.from_space(env.observation_space), env.action_space,
                   np.random.SeedSequence(0), cfg.env.env_id)
    env.close()
    agent.teacher.actor.load_state_dict(ckpt["agent"]["teacher"]["actor"])
    return PolicyController(agent.teacher_policy(), {"proprioception": True, "privileged": True})


def evaluate_teacher(run: Path, episodes: int, target: str = "flights") -> dict:
    controller = teacher_controller(run)
    return {terrain: _on(controller, terrain, episodes) for terrain, _, _ in TARGETS[target]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("runs/teacher_student"))
    parser.add_argument("--preset", default="teacher-student")
    parser.add_argument("--target", choices=sorted(TARGETS), default="flights")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--json", type=Path, default=None, help="Also write the result here.")
    parser.add_argument("--no-teacher", action="store_true", help="Do not evaluate the teachers (200 episodes each).")
    args = parser.parse_args()
    result = {"preset": args.preset, "target": args.target, "sets": args.sets, "episodes": args.episodes,
              "seeds": []}
    for seed in args.seeds:
        run = args.out / f"seed_{seed}"
        cfg = make_config(args.preset, sets=[*args.sets, f"seed={seed}"])
        # a finished run with this config is kept as it is; an unfinished one, or one given more
        # student rounds, continues
        train(cfg, run, resume=run.is_dir(), progress=True)
        summary = json.loads((run / SUMMARY).read_text())
        entry = {"seed": seed, "run": str(run), "total_env_steps": summary["steps"], "total_wall_s": summary["wall_s"],
                 "hand_over": hand_over(run), "snapshots": [], "first_met": None}
        if not args.no_teacher:
            entry["teacher"] = evaluate_teacher(run, args.episodes, args.target)
            print(json.dumps({"seed": seed, "teacher": entry["teacher"]}), flush=True)
        # The run keeps as best.pt the evaluation with the greatest key (its own 10-30 episodes): walk its
        # rounds in order as it did, score each snapshot that became its best, and stop at the first that
        # meets the target: from then on what the run hands a user is at the target.
        best_key = None
        for path in sorted((run / EVALS).glob("step_*.pt")):
            meta = load_checkpoint(path, require=("eval",))
            key = snapshot_key(meta["eval"], meta.get("eval_also", {}))
            if best_key is not None and not key > best_key:
                continue
            best_key = key
            row = evaluate_snapshot(path, args.episodes, args.target)
            print(json.dumps({"seed": seed, **row}), flush=True)
            entry["snapshots"].append(row)
            if row["met"]:
                entry["first_met"] = row
                break
        # and the run's final best.pt, what a user takes once it has ended
        kept = f"step_{load_checkpoint(run / BEST, require=('step',))['step']:09d}"
        scored = {row["snapshot"]: row for row in entry["snapshots"]}
        entry["kept_best"] = scored.get(kept) or evaluate_snapshot(run / EVALS / f"{kept}.pt", args.episodes,
                                                                   args.target)
        print(json.dumps({"seed": seed, "kept_best": entry["kept_best"]}), flush=True)
        result["seeds"].append(entry)
    text = json.dumps(result, indent=1)
    print(text)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")


if __name__ == "__main__":
    main()
