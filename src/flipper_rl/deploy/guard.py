"""A tip-over guard on what a robot has: the IMU's attitude and rates, and the flipper encoders.

It sits between a policy and the servos. Each control step it updates an attitude estimate from the
step's mean gyro and specific force (a complementary filter: the gyro's integral, pulled towards the
accelerometer's gravity direction), predicts the pitch ``horizon_s`` ahead from the pitch rate, and when
that prediction passes ``engage_deg`` nose up or ``engage_down_deg`` nose down it takes over: the
flipper pair on the side the chair is tipping towards is pressed to its limit (tips down, the support
polygon extended that way) and, with ``stop_belts``, the belts stop; with ``reverse_fraction``, a chair
tipping backwards (nose up: a climb beyond it) is backed down, the belts running backwards at that
fraction of their speed. It hands back once the chair has been back under ``release_deg`` and turning
slower than ``release_rate_deg_s`` for ``hold_s``. With ``refuse_climb`` it does not hand back a climb
it took over: once calm, the belts stay stopped until :meth:`TipGuard.reset`, where a chair would wait
for its attendant rather than try the same flight again.

Why these signals (measured in the simulation, ``benchmarks/tip_guard.py``): on held-out flights down
with a 120 kg passenger, every chair that went over pitched past 45 deg 0.5-1.75 s before it did and
turned towards it at 0.3-1 rad/s, while no chair that did not go over pitched past 44 deg. The
force-angle margin needs the contacts, which a robot does not measure.

Sign conventions (the chassis' body frame, as :mod:`flipper_rl.sim.sensors` reports it): pitch > 0 is
nose up; the pitch rate is ``-gyro_y``; the accelerometer's pitch is ``atan2(f_x, f_z)``; a flipper
angle > 0 raises its tips, so pressing a pair down is its negative limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flipper_rl.validation import setting, validate_fields


@dataclass(frozen=True)
class GuardConfig:
    """When the guard takes over and hands back."""

    engage_deg: float = setting(45.0, gt=0.0, le=90.0)
    """Predicted pitch nose up beyond which it takes over (deg)."""
    engage_down_deg: float = setting(45.0, gt=0.0, le=90.0)
    """Predicted pitch nose down beyond which it takes over (deg; 90: never before the chair is vertical)."""
    horizon_s: float = setting(0.25, ge=0.0, le=5.0)
    """How far ahead it predicts the pitch from its rate (s)."""
    release_deg: float = setting(15.0, ge=0.0, le=90.0)
    """It hands back below this pitch (deg)..."""
    release_rate_deg_s: float = setting(10.0, gt=0.0, le=1000.0)
    """...turning slower than this (deg/s)..."""
    hold_s: float = setting(0.5, ge=0.0, le=60.0)
    """...for this long (s)."""
    filter_gain: float = setting(0.85, ge=0.0, le=1.0)
    """Weight of the gyro's integral against the accelerometer's pitch per step, 0-1 (1: gyro only, which
    drifts; 0: accelerometer only, which reads the chair's own acceleration too)."""
    stop_belts: bool = False
    """Stop the belts while it holds the chair."""
    reverse_fraction: float = setting(0.0, ge=0.0, le=1.0)
    """While it holds a chair tipping backwards (nose up), run the belts backwards at this fraction of their
    speed, 0-1 (0: as ``stop_belts`` says). Measured: on flights too steep for the chair every climb went over
    backwards while the pitch rose 3-4 deg a control step past 40 deg (docs/carry-beyond.md)."""
    refuse_climb: bool = False
    """After a nose-up takeover, keep the belts stopped and the flippers where the guard last held them to
    the episode's end (measured: with the flippers handed back, a policy still climbing in its head tipped a
    refused chair over on its stopped belts)."""

    def __post_init__(self) -> None:
        validate_fields(self)
        for name in ("engage_deg", "engage_down_deg"):  # else it would hand back as soon as it took over
            if self.release_deg >= getattr(self, name):
                raise ValueError(f"release_deg={self.release_deg!r} with {name}={getattr(self, name)!r}; allowed: "
                                 f"release_deg < {name}")


@dataclass(frozen=True)
class GuardDecision:
    """One step's verdict.

    Attributes:
        active: The guard holds the chair (the command below replaces the policy's). After a refused
            climb it is False while ``belt_scale`` stays 0 and the flippers stay where it held them.
        flippers_rad: The flipper command (front pair, rear pair), rad.
        belt_scale: The factor on the belts' speed: 1 as the policy drives them, 0 stopped, below 0
            backwards (a fraction of their speed).
        pitch_deg: The estimated pitch. predicted_deg: The pitch predicted ``horizon_s`` ahead.
    """

    active: bool
    flippers_rad: tuple[float, float]
    belt_scale: float
    pitch_deg: float
    predicted_deg: float

    @property
    def drive(self) -> bool:
        """The belts drive forward (the policy's speed, or the guard lets them)."""
        return self.belt_scale > 0


class PitchFilter:
    """The chassis' pitch from the step's mean gyro and specific force: the gyro's integral pulled towards the
    accelerometer's pitch by ``1 - gain`` each step (module docstring). A non-finite reading leaves the
    estimate to the gyro alone, or as it was.

    Attributes:
        pitch_rad: The estimate (> 0 nose up). rate_rad_s: The last step's pitch rate.
    """

    def __init__(self, gain: float, dt_s: float) -> None:
        self.gain, self.dt_s = float(gain), float(dt_s)
        self.pitch_rad, self.rate_rad_s = 0.0, 0.0

    def update(self, gyro_rad_s: np.ndarray, accel_mps2: np.ndarray) -> float:
        """Update with one step's means, gyro (3,) and specific force (3,); return the pitch (rad)."""
        gyro = np.asarray(gyro_rad_s, dtype=np.float64)
        accel = np.asarray(accel_mps2, dtype=np.float64)
        self.rate_rad_s = -float(gyro[1]) if np.all(np.isfinite(gyro)) else 0.0
        if np.all(np.isfinite(accel)) and (accel[0] != 0.0 or accel[2] != 0.0):
            measured = math.atan2(float(accel[0]), float(accel[2]))
            self.pitch_rad = self.gain * (self.pitch_rad + self.rate_rad_s * self.dt_s) + (1 - self.gain) * measured
        else:
            self.pitch_rad += self.rate_rad_s * self.dt_s
        return self.pitch_rad


class TipGuard:
    """The guard's state across one episode (module docstring). ``pitch_rad``: its pitch estimate.

    Args:
        config: When it takes over and hands back.
        limit_rad: The flippers' travel limit (the export contract's), the posture it presses to.
        dt_s: The control period (s).
    """

    def __init__(self, config: GuardConfig, limit_rad: float, dt_s: float) -> None:
        if not (math.isfinite(limit_rad) and limit_rad > 0 and math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"TipGuard needs a positive finite limit_rad and dt_s, not {limit_rad!r}, {dt_s!r}")
        self.config, self.limit_rad, self.dt_s = config, float(limit_rad), float(dt_s)
        self.reset()

    def reset(self) -> None:
        """A new episode: level, not engaged."""
        self.filter = PitchFilter(self.config.filter_gain, self.dt_s)
        self.active = False
        self._towards = 0.0
        self._calm_s = 0.0
        self.interventions = 0
        self.refused = False
        self._held = (0.0, 0.0)

    @property
    def pitch_rad(self) -> float:
        return self.filter.pitch_rad

    def step(self, gyro_rad_s: np.ndarray, accel_mps2: np.ndarray, policy_flippers_rad: np.ndarray) -> GuardDecision:
        """Update with the step's mean gyro (3,) and specific force (3,), and decide on the policy's
        flipper command (2,). A non-finite reading leaves the estimate as it was (the runtime's own
        fault handling deals with dead sensors)."""
        c = self.config
        self.filter.update(gyro_rad_s, accel_mps2)
        rate = self.filter.rate_rad_s
        predicted = self.pitch_rad + rate * c.horizon_s
        if not self.active and (predicted > math.radians(c.engage_deg)
                                or -predicted > math.radians(c.engage_down_deg)):
            self.active, self._towards, self._calm_s = True, math.copysign(1.0, predicted), 0.0
            self.interventions += 1
        elif self.active:
            calm = abs(self.pitch_rad) < math.radians(c.release_deg) and abs(rate) < math.radians(c.release_rate_deg_s)
            self._calm_s = self._calm_s + self.dt_s if calm else 0.0
            if self._calm_s >= c.hold_s:
                self.active = False
                self.refused = self.refused or (c.refuse_climb and self._towards > 0)
        flippers = np.clip(np.asarray(policy_flippers_rad, dtype=np.float64)[:2], -self.limit_rad, self.limit_rad)
        belt_scale = 0.0 if self.refused else 1.0
        if self.refused and not self.active:
            flippers[:] = self._held
        if self.active:
            # tipping nose-down: the front pair's tips down ahead; nose-up: the rear pair's tips down behind
            flippers[0 if self._towards < 0 else 1] = -self.limit_rad
            if self._towards > 0 and c.reverse_fraction > 0:
                belt_scale = -c.reverse_fraction
            elif c.stop_belts:
                belt_scale = 0.0
            self._held = (float(flippers[0]), float(flippers[1]))
        return GuardDecision(self.active, (float(flippers[0]), float(flippers[1])), belt_scale,
                             math.degrees(self.pitch_rad), math.degrees(predicted))
