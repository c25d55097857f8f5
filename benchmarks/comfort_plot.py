"""One climb's ride, two controllers side by side: the seat's ISO 2631-1 weighted vertical acceleration and
the seat's pitch over time.

    .venv/bin/python benchmarks/comfort_plot.py --out docs/comfort/climb.png

``tracked-chair-cushion`` with an 80 kg passenger on the ``standard`` flight (seed 0), at the comfort cells'
1.25 ms physics step (``COMFORT_PHYSICS_DT_S``): the scripted
controller (true state, the seat levelled by the chair) and ``pretrained-passenger``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

CONTROLLERS = ("scripted", "pretrained-passenger")


def ride(name: str) -> tuple[np.ndarray, np.ndarray, float, dict]:
    """(time s, weighted vertical acceleration, sample rate, the episode's report) of one climb."""
    import gymnasium as gym

    import flipper_rl
    from flipper_rl.agents.policies.load import controller_factory
    from flipper_rl.control.evaluation import run_episode
    from flipper_rl.envs.seat_log import SeatLog
    from flipper_rl.experiments.robustness_cells import COMFORT_PHYSICS_DT_S
    from flipper_rl.sim.comfort import weighted

    make, needs = controller_factory(name, flipper_rl.ENV_ID, "tracked-chair-cushion")
    env = gym.make(flipper_rl.ENV_ID, **{**needs, "robot": "tracked-chair-cushion", "passenger_kg": 80.0,
                                         "passenger_com_above_seat_m": 0.25, "physics_dt_s": COMFORT_PHYSICS_DT_S})
    log = SeatLog()
    controller = make(0)

    class Recording:  # the controller, attaching the seat log on its first action of the episode
        def reset(self, seed=None):
            controller.reset(seed)
            self.first = True

        def act(self, obs, base):
            if self.first:
                log.attach(base)
                self.first = False
            return controller.act(obs, base)

    result = run_episode(env, Recording(), 0)
    log.detach()
    rows = log.samples
    t = np.arange(len(rows)) / log.fs_hz
    az = weighted(rows[:, 2] - rows[0, 2], "Wk", log.fs_hz)
    env.close()
    return t, az, np.degrees(rows[:, 4]), {"av": result.comfort_av_mps2, "pitch": result.peak_seat_pitch_deg,
                                            "time": result.time_to_goal_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from flipper_rl.storage import save_figure

    fig = Figure(figsize=(11, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(CONTROLLERS), sharex=True, sharey="row")
    for col, name in enumerate(CONTROLLERS):
        t, az, pitch, fig_ = ride(name)
        axes[0, col].plot(t, az, lw=0.6)
        axes[0, col].set_title(f"{name}: a_v {fig_['av']:.2f} m/s^2, goal at {fig_['time']:.1f} s")
        axes[1, col].plot(t, pitch, lw=1.0, color="C1")
        axes[1, col].set_xlabel("time (s)")
        print(f"{name}: a_v {fig_['av']:.3f} m/s^2, peak seat pitch {fig_['pitch']:.1f} deg, time {fig_['time']}")
    axes[0, 0].set_ylabel("Wk-weighted vertical\nseat acceleration (m/s^2)")
    axes[1, 0].set_ylabel("seat pitch from level (deg)")
    fig.suptitle("tracked-chair-cushion, 80 kg, the standard flight (seed 0), physics step 1.25 ms")
    save_figure(fig, args.out)


if __name__ == "__main__":
    main()
