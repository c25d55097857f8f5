"""Where a controller's ride comes from: the ISO 2631-1 weighted RMS and VDV per seat axis (x fore-aft,
y lateral, z vertical), the seat's peak pitch and the time, per controller and terrain (docs/comfort.md).

Run: .venv/bin/python benchmarks/comfort_axes.py --controllers scripted,docs/comfort/climb-comfort-run/student.pt \
        [--terrains heldout,stairs-down-heldout] [--episodes 10] [--passenger-kg 80] [--full-speed] [--json OUT]

Each controller runs the same seeded episodes (0 .. episodes-1) on ``tracked-chair-cushion`` at the 1.25 ms
physics step with the flipper and speed actions (the scripted controller's speed rule), the passenger of
``--passenger-kg`` at the comfort cells' centre-of-mass height; the figures are the means over the episodes
of ``info["comfort"]`` (:class:`flipper_rl.envs.seat_log.SeatComfort`). ``--full-speed`` overrides every
controller's speed action with full speed: what the speed lever's use adds to the ride.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.envs.seat_log import SeatComfort
from flipper_rl.experiments.robustness_cells import COMFORT_PASSENGERS, COMFORT_PHYSICS_DT_S
from flipper_rl.sim.terrain.catalogue import env_id_for
from flipper_rl.validation import with_needs

ROBOT = "tracked-chair-cushion"


def ride(controller: str, terrain: str, episodes: int, passenger_kg: float, full_speed: bool = False) -> dict:
    """The mean per-axis figures of ``controller`` over ``episodes`` seeded episodes of ``terrain``."""
    com = dict(COMFORT_PASSENGERS).get(passenger_kg)
    if com is None:
        allowed = ", ".join(f"{kg:g}" for kg, _ in COMFORT_PASSENGERS)
        raise SystemExit(f"--passenger-kg {passenger_kg:g}: allowed {allowed} (the comfort cells' passengers)")
    env_id = env_id_for(terrain)
    factory, needs = controller_factory(controller, env_id, ROBOT)
    kwargs = with_needs(needs, {"robot": ROBOT, "passenger_kg": passenger_kg, "passenger_com_above_seat_m": com,
                                "physics_dt_s": COMFORT_PHYSICS_DT_S, "actions": ["flippers", "speed"]})
    env = SeatComfort(gym.make(env_id, terrain=terrain, **kwargs))
    reports, successes = [], 0
    try:
        for seed in tqdm(range(episodes), desc=f"{Path(controller).name} {terrain}", leave=False):
            agent = factory(seed)
            if hasattr(agent, "reset"):
                agent.reset()
            obs, info = env.reset(seed=seed)
            done = False
            while not done:
                action = np.array(agent.act(obs, env.unwrapped), np.float32)
                if full_speed:
                    action[env.unwrapped.layout.speed_index] = 1.0
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            reports.append(info["comfort"])
            successes += bool(info.get("goal_reached"))
    finally:
        env.close()

    def mean(key: str) -> list[float] | float:
        return np.round(np.mean([np.asarray(r[key], float) for r in reports], axis=0), 3).tolist()
    return {"controller": controller, "terrain": terrain, "episodes": episodes, "passenger_kg": passenger_kg,
            "full_speed": full_speed,
            "success_rate": successes / episodes, "weighted_rms_xyz_mps2": mean("weighted_rms_mps2"),
            "vdv_xyz_mps175": mean("vdv_mps175"), "av_mps2": mean("av_mps2"),
            "peak_seat_pitch_deg": mean("peak_seat_pitch_deg"), "duration_s": mean("duration_s")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controllers", required=True, help="Comma-separated controllers (names or files).")
    parser.add_argument("--terrains", default="heldout,stairs-down-heldout")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--passenger-kg", type=float, default=80.0)
    parser.add_argument("--full-speed", action="store_true", help="Override the speed action with full speed.")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = [ride(c.strip(), t.strip(), args.episodes, args.passenger_kg, args.full_speed)
            for c in args.controllers.split(",") for t in args.terrains.split(",")]
    print("| controller | terrain | success | a_w x / y / z (m/s^2) | VDV x / y / z (m/s^1.75) | a_v (m/s^2) "
          "| mean peak seat pitch (deg) | episode (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['controller']} | {r['terrain']} | {r['success_rate']:.2f} | "
              f"{' / '.join(f'{v:.2f}' for v in r['weighted_rms_xyz_mps2'])} | "
              f"{' / '.join(f'{v:.1f}' for v in r['vdv_xyz_mps175'])} | {r['av_mps2']:.2f} | "
              f"{r['peak_seat_pitch_deg']:.0f} | {r['duration_s']:.1f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
