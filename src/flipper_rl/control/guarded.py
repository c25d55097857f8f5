"""Any controller with the deploy runtime's tip-over guard between it and the simulated chair.

:class:`GuardedController` wraps a controller (``reset(seed)``, ``act(obs, env)``) and passes each of its
actions through a :class:`~flipper_rl.deploy.guard.TipGuard` fed, as on a robot, with the IMU's mean over
the control step: the chassis' gyro and specific force averaged over the step's physics steps, then read
through the env's IMU (its noise, and the episode's bias and extra noise where it is randomised) once,
from the wrapper's own random stream so that the episode's draws stay what they are without the guard.
One sample's noise on the mean is more than a robot's mean of its 400 Hz samples carries: the guard is
measured on a noisier IMU than it would have. Where the guard stops or reverses the belts,
:class:`~flipper_rl.control.belts.BeltDriver` plays the chair's belt driver. An evaluation therefore
measures the chair with and without the guard on the same seeds. (Neither the observation's ``imu``, a
mean over the 1 s frame stack, nor one control-instant sample will do: the first lags a chair going over
by seconds, the second reads the shock of every nosing.)
"""

from __future__ import annotations

import numpy as np

from flipper_rl.control.belts import BeltDriver
from flipper_rl.control.names import split_suffix
from flipper_rl.deploy.guard import GuardConfig, TipGuard

IMU_STREAM = 0x6A7D
"""Mixed with the episode's seed: the stream of the guard's IMU samples."""
GUARD_SUFFIX = "+guard"
"""A controller name with this suffix (``pretrained-carry+guard``) is that controller behind
:data:`CARRY_GUARD`, wherever a controller is named (eval, robustness matrices, benchmarks)."""
CARRY_GUARD = GuardConfig(engage_down_deg=90.0, reverse_fraction=0.5, refuse_climb=True)
"""The guard of the chair that carries a person: it braces and backs the chair off a climb it is tipping
backwards on, then refuses that climb. It leaves a chair pitching nose down alone: there it took over on 5
of 30 held-out descents with 120 kg that did not tip over, and bracing does not stop a chair already going
over forwards (docs/guard.md). docs/carry-beyond.md has the figures."""


def split_guard(spec: str) -> tuple[str, GuardConfig | None]:
    """(the controller's own name, the guard it runs behind or None) for a controller name."""
    name, guarded = split_suffix(spec, GUARD_SUFFIX)
    return name, CARRY_GUARD if guarded else None


def guarded_factory(factory, config: GuardConfig | None):
    """A controller factory (seed -> controller) whose controllers run behind ``config``'s guard (None:
    ``factory`` itself)."""
    if config is None:
        return factory
    return lambda seed: GuardedController(factory(seed), config)


class StepMeanImu:
    """The IMU's reading of the chassis' mean motion over each control step (module docstring), for one
    controller wrapper at a time on an env: a physics hook sums the chassis' gyro and specific force, and
    :meth:`read` puts their mean through the env's IMU once, from this reader's own random stream.

    Args:
        stream: Mixed with the episode's seed: the stream of its samples (one per kind of wrapper).
    """

    def __init__(self, stream: int) -> None:
        self.stream = stream
        self._env = None
        self._sum, self._samples = np.zeros(6), 0
        self._rng = np.random.default_rng([stream])

    def reset(self, seed: int | None) -> None:
        """A new episode: detach from the last env; the samples' stream restarts from the episode's seed (the
        env's generator is the episode's, and drawing from it would change it)."""
        self._detach()
        self._rng = np.random.default_rng(None if seed is None else [self.stream, seed])

    def _detach(self) -> None:
        if self._env is not None and self._sample in self._env.physics_hooks:
            self._env.physics_hooks.remove(self._sample)
        self._env, self._sum, self._samples = None, np.zeros(6), 0

    def _sample(self, env) -> None:
        self._sum[:3] += env.robot.gyro
        self._sum[3:] += env.robot.accel
        self._samples += 1

    def read(self, env) -> np.ndarray:
        """Gyro (3,) and specific force (3,) as the IMU reads the mean since the last call (the env's own
        reading before the first)."""
        if self._env is not env:
            self._detach()
            self._env = env
            # a reader of this stream that drove this env before and was not reset since (a new wrapper per
            # episode) left its hook there: one controller drives an env at a time, so that hook goes
            env.physics_hooks[:] = [h for h in env.physics_hooks
                                    if getattr(getattr(h, "__self__", None), "stream", None) != self.stream]
            env.physics_hooks.append(self._sample)
        if not self._samples:
            return np.asarray(env.latest_imu, dtype=np.float64)
        mean = self._sum / self._samples
        self._sum, self._samples = np.zeros(6), 0
        gyro, accel = env.chair.sensors.imu(mean[:3], mean[3:], self._rng)
        return env.imu.read(gyro, accel, self._rng).astype(np.float64)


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
        self.imu = StepMeanImu(IMU_STREAM)

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)
        self.imu.reset(seed)
        self.guard = None
        self.active_steps = 0

    def act(self, obs, env) -> np.ndarray:
        if self.guard is None:  # the first step of an episode: the env's limits, control period and belt speed
            self.guard = TipGuard(self.config, env.chair.flipper_limit_rad, env.control_dt_s)
            self._belts = BeltDriver(env)
        action = np.array(self.inner.act(obs, env), dtype=np.float64)
        imu = self.imu.read(env)
        limit = self.guard.limit_rad
        decision = self.guard.step(imu[:3], imu[3:], action[:2] * limit)
        if decision.active or decision.belt_scale != 1.0:
            self.active_steps += 1
            action[:2] = np.asarray(decision.flippers_rad) / limit
        self._belts.drive(env, decision.belt_scale, action)
        return action.astype(np.float32)
