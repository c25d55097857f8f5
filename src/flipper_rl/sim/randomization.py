"""Domain randomisation: ranges of the robot, passenger and sensor parameters, one episode's draw of
them, and the IMU offsets they parameterise (the depth image's corruptions: :mod:`flipper_rl.sim.sensor_noise`).

A :class:`DomainRandomization` holds (low, high) ranges; :meth:`DomainRandomization.draw` turns it
into one episode's :class:`Perturbation` with draws from a ``numpy.random.Generator`` only, so the
same seed gives the same episode.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, replace

import numpy as np

from flipper_rl.sim.terrain.base import SPLITS, checker_cell
from flipper_rl.validation import bounds, check_choice, check_instance, validate_fields

RANGE_LIMITS: dict[str, tuple[float, float]] = {
    "passenger_kg": (0.0, 200.0), "passenger_com_dx_m": (-0.2, 0.2), "passenger_com_dz_m": (-0.3, 0.3),
    "friction_scale": (0.3, 2.0), "belt_speed_scale": (0.5, 1.5),
    "servo_strength_scale": (0.3, 1.5), "servo_speed_scale": (0.3, 1.5), "action_delay_s": (0.0, 2.0),
    "imu_gyro_noise_std_rad_s": (0.0, 1.0), "imu_accel_noise_std_mps2": (0.0, 5.0),
    "imu_gyro_bias_rad_s": (0.0, 0.5), "imu_accel_bias_mps2": (0.0, 2.0),
    "depth_hole_fraction": (0.0, 0.5), "depth_drop_prob": (0.0, 0.5),
}
"""Absolute limits, inclusive, of every range of :class:`DomainRandomization` and of its draws."""
MAX_SPLIT_TRIES = 200
"""Rejection-sampling budget of a split draw: each try lands in the wanted half with probability 1/2."""
_PARITY = {"train": 0, "heldout": 1}  # checker-cell sum mod 2 of each split


def _range(name: str, default: tuple[float, float] | None):
    lo, hi = RANGE_LIMITS[name]
    return field(default=default, metadata=bounds(ge=lo, le=hi, min_len=2, max_len=2))


def _value(name: str, default, axes: int | None = None):
    """Field of one drawn value (``axes``: a per-axis bias, symmetric about 0) within its limits."""
    lo, hi = RANGE_LIMITS[name]
    if axes is None:
        return field(default=default, metadata=bounds(ge=lo, le=hi))
    return field(default=default, metadata=bounds(ge=-hi, le=hi, min_len=axes, max_len=axes))


@dataclass(frozen=True)
class Perturbation:
    """One episode's concrete perturbation; the defaults (:data:`NOMINAL`) change nothing.

    Attributes:
        passenger_kg: Passenger mass (kg), or None to keep the robot's own payload.
        passenger_com_dx_m: Forward shift of the passenger's seated centre of mass from nominal (m).
        passenger_com_dz_m: Upward shift of that centre of mass (m).
        friction_scale: Factor on every contact's sliding friction.
        belt_speed_scale: Factor on the commanded belt speed.
        servo_strength_scale: Factor on the flipper servos' gain and torque limit.
        servo_speed_scale: Factor on the flipper servos' no-load speed.
        action_delay_s: Delay between an action and its effect (s).
        imu_gyro_noise_std_rad_s: Extra white-noise std on each gyro axis (rad/s), independent of
            the ``ImuSpec``'s own (the two stds add in quadrature).
        imu_accel_noise_std_mps2: Extra white-noise std on each accelerometer axis (m/s^2).
        imu_gyro_bias_rad_s: Constant gyro bias x, y, z for the episode (rad/s).
        imu_accel_bias_mps2: Constant accelerometer bias x, y, z (m/s^2).
        depth_noise: Apply the Kinect axial noise to depth images.
        depth_hole_fraction: Probability that a depth pixel reads 0 (no reading).
        depth_drop_prob: Probability that a camera frame is dropped and the previous one repeated.
    """

    passenger_kg: float | None = _value("passenger_kg", None)
    passenger_com_dx_m: float = _value("passenger_com_dx_m", 0.0)
    passenger_com_dz_m: float = _value("passenger_com_dz_m", 0.0)
    friction_scale: float = _value("friction_scale", 1.0)
    belt_speed_scale: float = _value("belt_speed_scale", 1.0)
    servo_strength_scale: float = _value("servo_strength_scale", 1.0)
    servo_speed_scale: float = _value("servo_speed_scale", 1.0)
    action_delay_s: float = _value("action_delay_s", 0.0)
    imu_gyro_noise_std_rad_s: float = _value("imu_gyro_noise_std_rad_s", 0.0)
    imu_accel_noise_std_mps2: float = _value("imu_accel_noise_std_mps2", 0.0)
    imu_gyro_bias_rad_s: tuple[float, ...] = _value("imu_gyro_bias_rad_s", (0.0, 0.0, 0.0), 3)
    imu_accel_bias_mps2: tuple[float, ...] = _value("imu_accel_bias_mps2", (0.0, 0.0, 0.0), 3)
    depth_noise: bool = False
    depth_hole_fraction: float = _value("depth_hole_fraction", 0.0)
    depth_drop_prob: float = _value("depth_drop_prob", 0.0)

    def __post_init__(self) -> None:
        validate_fields(self)

    def as_dict(self) -> dict:
        """JSON-ready form (biases as lists); ``Perturbation(**p.as_dict()) == p``."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}


NOMINAL = Perturbation()
"""The perturbation that changes nothing."""


@dataclass(frozen=True)
class DomainRandomization:
    """Ranges of an episode's :class:`Perturbation`, each a (low, high) pair with low <= high
    within :data:`RANGE_LIMITS`; (x, x) fixes the value at x. Defaults are the ``"full"`` preset.

    Attributes:
        passenger_kg: Passenger mass (kg), 0 to 200; None keeps the robot's own payload.
        passenger_com_dx_m: Forward COM shift of the passenger (m), +-0.2; None: no shift.
        passenger_com_dz_m: Upward COM shift of the passenger (m), +-0.3; None: no shift.
        friction_scale: Friction factor, 0.3 to 2.
        belt_speed_scale: Belt-speed factor, 0.5 to 1.5.
        servo_strength_scale: Servo gain and torque factor, 0.3 to 1.5.
        servo_speed_scale: Servo speed factor, 0.3 to 1.5.
        action_delay_s: Action delay (s), 0 to 2; the env refuses a delay >= its control step.
        imu_gyro_noise_std_rad_s: Extra gyro noise std (rad/s), 0 to 1.
        imu_accel_noise_std_mps2: Extra accelerometer noise std (m/s^2), 0 to 5.
        imu_gyro_bias_rad_s: Range of the episode's largest gyro bias b (rad/s), 0 to 0.5: b is
            drawn from it, then each axis's bias uniformly from [-b, b].
        imu_accel_bias_mps2: The same for the accelerometer (m/s^2), 0 to 2.
        depth_noise: Apply the Kinect axial noise model to depth images.
        depth_hole_fraction: Fraction of depth pixels that read 0, 0 to 0.5.
        depth_drop_prob: Probability a camera frame is dropped (previous one repeated), 0 to 0.5.
        split: ``"all"``, or ``"train"`` / ``"heldout"``: the halves of a checkerboard of quarters
            of ``passenger_kg`` x ``friction_scale`` (see :meth:`cell_parity`).
    """

    passenger_kg: tuple[float, float] | None = _range("passenger_kg", (40.0, 120.0))
    passenger_com_dx_m: tuple[float, float] | None = _range("passenger_com_dx_m", (-0.05, 0.05))
    passenger_com_dz_m: tuple[float, float] | None = _range("passenger_com_dz_m", (0.0, 0.2))
    friction_scale: tuple[float, float] = _range("friction_scale", (0.85, 1.15))
    belt_speed_scale: tuple[float, float] = _range("belt_speed_scale", (0.9, 1.1))
    servo_strength_scale: tuple[float, float] = _range("servo_strength_scale", (0.8, 1.2))
    servo_speed_scale: tuple[float, float] = _range("servo_speed_scale", (0.8, 1.2))
    action_delay_s: tuple[float, float] = _range("action_delay_s", (0.0, 0.1))
    imu_gyro_noise_std_rad_s: tuple[float, float] = _range("imu_gyro_noise_std_rad_s", (0.0, 0.05))
    imu_accel_noise_std_mps2: tuple[float, float] = _range("imu_accel_noise_std_mps2", (0.0, 0.5))
    imu_gyro_bias_rad_s: tuple[float, float] = _range("imu_gyro_bias_rad_s", (0.0, 0.02))
    imu_accel_bias_mps2: tuple[float, float] = _range("imu_accel_bias_mps2", (0.0, 0.2))
    depth_noise: bool = True
    depth_hole_fraction: tuple[float, float] = _range("depth_hole_fraction", (0.0, 0.05))
    depth_drop_prob: tuple[float, float] = _range("depth_drop_prob", (0.0, 0.05))
    split: str = "all"

    def __post_init__(self) -> None:
        check_choice("split", self.split, SPLITS)  # first: its message lists the splits
        validate_fields(self)
        for name in RANGE_LIMITS:
            lo_hi = getattr(self, name)
            if lo_hi is not None and lo_hi[0] > lo_hi[1]:
                raise ValueError(f"{name}={lo_hi!r}; allowed: (low, high) with low <= high")

    def cell_parity(self, passenger_kg: float | None, friction_scale: float) -> int | None:
        """Checker-cell parity of a draw: 0 for ``"train"`` cells, 1 for ``"heldout"``.

        The cells are the quarters of each non-degenerate range (low < high) among ``passenger_kg``
        and ``friction_scale``; None when neither is, and then a split restricts nothing.
        """
        cells = [checker_cell(value, lo_hi) for value, lo_hi in
                 ((passenger_kg, self.passenger_kg), (friction_scale, self.friction_scale))
                 if lo_hi is not None and lo_hi[0] < lo_hi[1]]
        return sum(cells) % 2 if cells else None

    def draw(self, rng: np.random.Generator) -> Perturbation:
        """One episode's perturbation, every value uniform in its range and drawn from ``rng``.

        A split redraws passenger mass and friction (rejection sampling) until they fall in one of
        its cells; the other values are drawn once, after them.

        Raises:
            ValueError: If ``rng`` is not a ``numpy.random.Generator``.
            RuntimeError: If no draw in :data:`MAX_SPLIT_TRIES` fell in the split: only ranges a
                few floating-point steps wide can do that.
        """
        check_instance("rng", rng, np.random.Generator)
        for _ in range(MAX_SPLIT_TRIES):
            mass = _uniform(rng, self.passenger_kg)
            friction = _uniform(rng, self.friction_scale)
            parity = self.cell_parity(mass, friction)
            if self.split == "all" or parity is None or parity == _PARITY[self.split]:
                break
        else:
            raise RuntimeError(f"no draw in {MAX_SPLIT_TRIES} tries fell in split={self.split!r} with "
                               f"passenger_kg={self.passenger_kg!r}, friction_scale={self.friction_scale!r}")
        values = {name: _uniform(rng, getattr(self, name)) for name in RANGE_LIMITS
                  if name not in ("passenger_kg", "friction_scale")}
        for name in ("passenger_com_dx_m", "passenger_com_dz_m"):
            if values[name] is None:  # no range: no shift
                values[name] = 0.0
        for name in ("imu_gyro_bias_rad_s", "imu_accel_bias_mps2"):
            b = values[name]
            values[name] = tuple(float(v) for v in np.clip(rng.uniform(-b, b, 3), -b, b))
        return Perturbation(passenger_kg=mass, friction_scale=friction, depth_noise=self.depth_noise, **values)


def _uniform(rng: np.random.Generator, lo_hi: tuple[float, float] | None) -> float | None:
    """Uniform draw in ``lo_hi`` (None for None); clipped, as rounding may put it past high."""
    if lo_hi is None:
        return None
    return float(np.clip(rng.uniform(*lo_hi), *lo_hi))


_FIXED = DomainRandomization(
    passenger_kg=None, passenger_com_dx_m=None, passenger_com_dz_m=None, friction_scale=(1.0, 1.0),
    belt_speed_scale=(1.0, 1.0), servo_strength_scale=(1.0, 1.0), servo_speed_scale=(1.0, 1.0),
    action_delay_s=(0.0, 0.0), imu_gyro_noise_std_rad_s=(0.0, 0.0), imu_accel_noise_std_mps2=(0.0, 0.0),
    imu_gyro_bias_rad_s=(0.0, 0.0), imu_accel_bias_mps2=(0.0, 0.0), depth_noise=False,
    depth_hole_fraction=(0.0, 0.0), depth_drop_prob=(0.0, 0.0),
)
_FULL = DomainRandomization()


def _only(*names: str) -> DomainRandomization:
    """Everything fixed at nominal except ``names``, which keep the full preset's ranges."""
    return replace(_FIXED, **{n: getattr(_FULL, n) for n in names})


RANDOMIZATIONS: dict[str, DomainRandomization] = {
    "none": _FIXED,
    "sensors": _only("depth_noise", "depth_hole_fraction", "depth_drop_prob", "imu_gyro_noise_std_rad_s",
                     "imu_accel_noise_std_mps2", "imu_gyro_bias_rad_s", "imu_accel_bias_mps2"),
    "actuation": _only("servo_strength_scale", "servo_speed_scale", "belt_speed_scale", "action_delay_s",
                       "friction_scale"),
    "passenger": _only("passenger_kg", "passenger_com_dx_m", "passenger_com_dz_m"),
    "full": _FULL,
}
"""Named presets, split ``"all"``. ``none`` draws :data:`NOMINAL` (passenger None: the robot's own
payload); the others randomise only their group, at the ``full`` ranges (the class defaults)."""


def randomization(name: str, split: str = "all") -> DomainRandomization:
    """The preset ``name`` of :data:`RANDOMIZATIONS` with ``split``.

    Raises:
        ValueError: For an unknown name (listing the allowed ones) or split.
    """
    check_choice("name", name, tuple(RANDOMIZATIONS))
    return replace(RANDOMIZATIONS[name], split=split)


def imu_offsets(p: Perturbation) -> tuple[np.ndarray, np.ndarray]:
    """The IMU's (bias (6,), extra noise std (6,)) of ``p``: gyro x, y, z then accelerometer x, y, z."""
    check_instance("p", p, Perturbation)
    bias = np.array(p.imu_gyro_bias_rad_s + p.imu_accel_bias_mps2, dtype=np.float64)
    std = np.array([p.imu_gyro_noise_std_rad_s] * 3 + [p.imu_accel_noise_std_mps2] * 3, dtype=np.float64)
    return bias, std
