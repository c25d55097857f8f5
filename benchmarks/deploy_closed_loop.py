"""Closed loop through the on-robot runtime: a shipped controller evaluated as torch, and through
``flipper_rl.deploy`` fed raw messages (the policy's own grid, or a real camera's images ray cast by the sim
with IMU samples at the physics rate), on the same seeded episodes.

    .venv/bin/python benchmarks/deploy_closed_loop.py --mode torch --out docs/deploy/closed_loop_torch.json
    .venv/bin/python benchmarks/deploy_closed_loop.py --mode grid --out docs/deploy/closed_loop_grid.json
    .venv/bin/python benchmarks/deploy_closed_loop.py --mode native --out docs/deploy/closed_loop_native.json

Modes: ``torch`` (the policy object, as ``flipper-rl eval``), ``grid`` (the exported ONNX graph through the
runtime, the env's 34 x 34 frames and control-instant IMU readings as messages), ``native`` (424 x 240 uint16
millimetre depth at 87 x 58 deg from the robot's camera mounts, resampled by the runtime; IMU at 400 Hz
averaged per control period by its stamps, or with ``--imu-mode latest`` the newest sample; the encoders). One
process per mode: run them side by side. ``--cell`` runs a matrix cell's conditions (a one-cell cells file)::

    .venv/bin/python benchmarks/deploy_closed_loop.py --policy pretrained-carry --mode native --imu-mode latest \
        --cell docs/robustness/runtime-native/carry-mixed-steered-120kg.json --seed 800000 --episodes 100 \
        --out docs/deploy/carry-120kg-native-latest-800000.json
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="pretrained")
    parser.add_argument("--mode", choices=("torch", "grid", "native"), required=True)
    parser.add_argument("--terrain", default="heldout")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cell", type=Path, default=None,
                        help="A matrix's cells file (.json, flipper-rl robustness --matrix FILE): its one cell's "
                             "terrain and env kwargs (passenger, steering, physics step) instead of --terrain's.")
    parser.add_argument("--imu-mode", choices=("period_mean", "latest"), default="period_mean",
                        help="native: the runtime's IMU reading per control period (the runtime's default, or the "
                             "newest sample, what the simulation fed the policy in training).")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    cell_kwargs: dict = {}
    if args.cell is not None:
        cells = json.loads(args.cell.read_text())
        if not isinstance(cells, list) or len(cells) != 1:
            raise SystemExit(f"--cell {args.cell}: give a cells file of exactly one cell, not {len(cells)}")
        args.terrain, cell_kwargs = cells[0]["terrain"], dict(cells[0].get("env_kwargs", {}))

    import torch

    from flipper_rl.agents.policies.load import controller_factory
    from flipper_rl.control.deployed import DeployedController
    from flipper_rl.control.evaluation import evaluate
    from flipper_rl.deploy import RuntimeConfig
    from flipper_rl.export import export_policy_dir
    from flipper_rl.sim.sensors import RobotCameraSpec
    from flipper_rl.sim.terrain.catalogue import env_id_for

    torch.set_num_threads(1)
    env_id = env_id_for(args.terrain)  # after --cell has set it
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if args.mode == "torch":
            make, needs = controller_factory(args.policy, env_id)
        else:
            export_policy_dir(args.policy, tmp)
            controller = DeployedController(tmp, camera=RobotCameraSpec() if args.mode == "native" else None,
                                            config=RuntimeConfig(imu_mode=args.imu_mode))
            make, needs = (lambda seed: controller), dict(controller.env_kwargs)
            robot = controller.runtime.contract.raw["robot"]["name"]
            if robot != "b-free":
                needs["robot"] = robot
        summary, results = evaluate(make, args.episodes, args.seed, {"terrain": args.terrain, **needs, **cell_kwargs},
                                    progress=True, env_id=env_id)
        statuses = {}
        if args.mode != "torch":
            for c in controller.commands:  # the last episode's
                statuses[c.status] = statuses.get(c.status, 0) + 1
    out = {"policy": args.policy, "mode": args.mode, "terrain": args.terrain, "episodes": args.episodes,
           "seed": args.seed, "wall_s": round(time.perf_counter() - start, 1),
           "machine": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%d"),
           "success_rate": summary["success_rate"], "flip_rate": summary["flip_rate"],
           "flips": sum(bool(r.flipped) for r in results), "mean_time_to_goal_s": summary.get("mean_time_to_goal_s"),
           "imu_mode": args.imu_mode if args.mode == "native" else None, "cell": cell_kwargs or None,
           "last_episode_statuses": statuses, "summary": summary,
           "episodes_by_seed": [{"seed": args.seed + i, "success": bool(r.success), "flipped": bool(r.flipped),
                                 "steps": int(r.steps)} for i, r in enumerate(results)]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=str) + "\n")
    print(json.dumps({k: v for k, v in out.items() if k != "summary"}))


if __name__ == "__main__":
    main()
