"""What the passenger feels, sampled at the physics rate: the seat's accelerometer, pitch and pitch rate.

:class:`SeatLog` hangs on an env's ``physics_hooks`` for one episode and records, after every physics
step (400 Hz), the ``seat_accel`` and ``seat_gyro`` sensors of the robot's ``seat_sensor`` site (at the
seat surface under the passenger, in the seat's frame) and the site's pitch from level. At the
episode's end :meth:`SeatLog.report` turns them into the ISO 2631-1 figures of
:mod:`flipper_rl.sim.comfort`; the :class:`SeatComfort` wrapper puts them in the last step's ``info``
(what evaluation reads). The figures measure the controller only where the seat has a cushion
(``seat.cushion_hz`` of the robot description): on a rigid seat the passenger rides the contacts'
stiffness, whose ringing at the step edges is the solver's, not the chair's.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from flipper_rl.sim.comfort import MIN_FS_HZ, ComfortReport, StreamingComfort, comfort_report


class SeatLog:
    """The seat's signals of one episode (attach after ``reset``, :meth:`report` at the end)."""

    def __init__(self) -> None:
        self._env = None
        self._hook = None
        self._rows: list[np.ndarray] = []

    def attach(self, env) -> None:
        """Start recording ``env`` (unwrapped, just reset), forgetting any earlier episode."""
        self.detach()
        m = env.model
        lo = int(m.sensor("seat_accel").adr[0])
        # seat_accel, seat_gyro, seat_quat are adjacent in the sensor list: one slice copy per physics step
        if int(m.sensor("seat_gyro").adr[0]) != lo + 3 or int(m.sensor("seat_quat").adr[0]) != lo + 6:
            raise ValueError("the robot's seat sensors are not adjacent (seat_accel, seat_gyro, seat_quat)")
        # A view of the ten values, made once: MjData's buffers stay where they are for the data's life, and
        # building the view anew (sensordata, then the slice) each physics step was half the hook's time.
        seat = env.data.sensordata[lo:lo + 10]
        self._rows = [seat.copy()]
        append = self._rows.append

        def record(_env) -> None:
            # The hook, 400 times a simulated second: one copy of the ten values. A closure over the view and
            # the list's append, not a method: no attribute look-ups (it was half the hook's cost again).
            append(seat.copy())

        self._hook = record
        self._env = env
        env.physics_hooks.append(record)
        self.fs_hz = 1.0 / env.physics_dt_s

    def detach(self) -> None:
        if self._env is not None and self._hook in self._env.physics_hooks:
            self._env.physics_hooks.remove(self._hook)
        self._env = None

    @property
    def samples(self) -> np.ndarray:
        """(n, 5): specific force x, y, z (m/s^2), pitch rate (rad/s), pitch (rad: rotation about the
        seat's y axis from level)."""
        return self.samples_from(0)

    def samples_from(self, start: int) -> np.ndarray:
        """:attr:`samples` from sample ``start`` on."""
        raw = np.asarray(self._rows[start:]).reshape(-1, 10)
        w, x, y, z = raw[:, 6], raw[:, 7], raw[:, 8], raw[:, 9]
        pitch = np.arcsin(np.clip(2.0 * (w * y - x * z), -1.0, 1.0))
        return np.column_stack([raw[:, :3], raw[:, 4], pitch])

    def report(self) -> ComfortReport | None:
        """The episode's ISO 2631-1 figures: None with fewer than 2 samples, or where the physics step
        is too long for the weightings (below :data:`~flipper_rl.sim.comfort.MIN_FS_HZ`, e.g. an env
        built with ``physics_dt_s=0.01``): the ride is then not measured, rather than measured wrong."""
        rows = self.samples
        if len(rows) < 2 or not self.fs_hz >= MIN_FS_HZ:
            return None
        return comfort_report(rows[:, :3], self.fs_hz, rows[:, 4], rows[:, 3])


class SeatStream:
    """The ``"comfort"`` reward's view of the seat: after each control step, the mean squared weighted
    acceleration, jerk and pitch of the physics steps it held (:class:`~flipper_rl.sim.comfort.StreamingComfort`)."""

    def __init__(self) -> None:
        self.log = SeatLog()

    def attach(self, env) -> None:
        """Start an episode (after ``reset``): fresh filters, the first sample as the seat at rest."""
        self.log.attach(env)
        self.filters = StreamingComfort(self.log.fs_hz)
        self.filters.push(self.log.samples_from(0)[:, :3])
        self._used = 1

    def step(self) -> tuple[float, float, float]:
        """(mean a_w^2 summed over the axes, mean jerk^2, mean pitch^2) of the samples since the last call."""
        rows = self.log.samples_from(self._used)
        self._used += len(rows)
        if not len(rows):
            return 0.0, 0.0, 0.0
        aw, jerk = self.filters.push(rows[:, :3])
        return float(np.mean(np.sum(aw**2, axis=1))), float(np.mean(jerk**2)), float(np.mean(rows[:, 4] ** 2))


class SeatComfort(gym.Wrapper):
    """Puts the episode's ISO 2631-1 figures in ``info["comfort"]`` at its last step (terminated or
    truncated), as Gymnasium's ``RecordEpisodeStatistics`` puts ``info["episode"]``: a
    :meth:`ComfortReport.to_dict <flipper_rl.sim.comfort.ComfortReport.to_dict>`, absent where the ride
    is not measured (a physics step longer than 4 ms). Wrap outside the time limit, so that a
    truncated episode's last step is seen: ``SeatComfort(gym.make(ENV_ID, ...))``.

    Recording costs a copy of ten sensor values per physics step and the filters once per episode
    (about 5 % of an episode's time, against a bare env step).

    Raises:
        ValueError: An env without the stairs env's physics hooks.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "physics_hooks"):
            raise ValueError(f"SeatComfort needs the stairs or terrain env (physics hooks), not {env.unwrapped!r}")
        self.log = SeatLog()

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.log.attach(self.env.unwrapped)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            self.log.detach()
            report = self.log.report()
            if report is not None:
                info = {**info, "comfort": report.to_dict()}
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        self.log.detach()
        super().close()
