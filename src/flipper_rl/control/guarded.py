"""Any controller with the deploy runtime's tip-over guard between it and the simulated chair.

:class:`GuardedController` wraps a controller (``reset(seed)``, ``act(obs, env)``) and passes each of its
actions through a :class:`~flipper_rl.deploy.guard.TipGuard` fed with what the robot's IMU reads at the
control instant (``env.latest_imu``: noisy, as a robot's would be), so that an evaluation measures the
chair with and without the guard on the same seeds. When the guard stops the belts the wrapper plays the
belt driver: the chair's belt speed is 0 while the guard holds it (the speed lever, where the layout
has one, only scales it).
"""

from __future__ import annotations

import numpy as np

from flipper_rl.deploy.guard import GuardConfig, TipGuard


class GuardedController:
    """``inner`` with the tip-over guard (module docstring).

    Attributes:
        guard: The guard of the current episode (``guard.interventions``: how often it took over).
        active_steps: Control steps the guard held the chair this episode.
    """

    def __init__(self, inner, config: GuardConfig | None = None) -> None:
        self.inner = inner
        self.config = config or GuardConfig()
        self.guard: TipGuard | None = None
        self.active_steps = 0

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)
        self.guard = None
        self.active_steps = 0

    def act(self, obs, env) -> np.ndarray:
        if self.guard is None:  # the first step of an episode: the env's limits, control period and belt speed
            self.guard = TipGuard(self.config, env.chair.flipper_limit_rad, env.control_dt_s)
            self._belt_mps = env.chair.belt_mps
        action = np.array(self.inner.act(obs, env), dtype=np.float64)
        imu = obs["imu"]
        limit = self.guard.limit_rad
        decision = self.guard.step(imu[:3], imu[3:], action[:2] * limit)
        if decision.active:
            self.active_steps += 1
            action[:2] = np.asarray(decision.flippers_rad) / limit
        if self.config.stop_belts:  # the chair's belt speed, which its speed lever (if any) scales
            env.chair.belt_mps = self._belt_mps if decision.drive else 0.0
            env.robot.set_belt_speed(env.chair.belt_mps * env.layout.speed_fraction(action))
        return action.astype(np.float32)
