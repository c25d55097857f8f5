"""The runtime's configuration and its output: :class:`RuntimeConfig` (fault handling, the IMU mode, the
tip-over guard) and :class:`Command` (one control step's output). Both are re-exported by
:mod:`flipper_rl.deploy.runtime`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flipper_rl.deploy.edge import EdgeConfig
from flipper_rl.deploy.guard import GuardConfig
from flipper_rl.deploy.imu import MODES
from flipper_rl.validation import bounds, check_choice, validate_fields

STATUSES = ("ok", "hold", "safe")
JOINT_RANGE_RAD = float(np.pi / 2)  # the widest flipper range a robot description allows (limit_deg <= 90)


@dataclass(frozen=True)
class RuntimeConfig:
    """How the runtime treats late, missing and bad inputs (times in seconds; docs/deploy.md, F1-F9).

    Attributes:
        depth_timeout_s, imu_timeout_s, joints_timeout_s: The oldest a sensor's newest valid input may be.
        safe_after_s: How long faults last before the step is safe. safe_flippers_rad: The safe posture's
            flipper angles, one per servo (None: where the encoders last said), within +-pi/2 and the
            model's flipper limits. latch_safe: Safe until ``reset()``.
        future_tolerance_s: How far after a step's time an input's stamp may lie (clock skew).
        blind_fraction: A frame with fewer valid pixels (of the policy's grid) is blind.
        blind_timeout_s: How long a camera may send only blind frames (0: not at all). The policy was
            trained with them: the front camera saw nothing for up to 9 s of a scripted climb.
        encoder_margin_rad: How far outside the flipper limits an encoder reading is still taken.
        guard: The tip-over guard on the ``ok`` steps (None: none; :mod:`flipper_rl.deploy.runtime_guard`).
        edge: The edge governor on the ``ok`` steps, before the guard (None: none;
            :mod:`flipper_rl.deploy.runtime_edge`).
    """

    depth_timeout_s: float = field(default=0.3, metadata=bounds(gt=0, le=60))
    imu_timeout_s: float = field(default=0.3, metadata=bounds(gt=0, le=60))
    joints_timeout_s: float = field(default=0.3, metadata=bounds(gt=0, le=60))
    safe_after_s: float = field(default=1.0, metadata=bounds(ge=0, le=600))
    safe_flippers_rad: tuple[float, ...] | None = field(
        default=None, metadata=bounds(ge=-JOINT_RANGE_RAD, le=JOINT_RANGE_RAD, min_len=2, max_len=4))
    future_tolerance_s: float = field(default=0.05, metadata=bounds(ge=0, le=1))
    blind_fraction: float = field(default=0.05, metadata=bounds(ge=0, le=1))
    blind_timeout_s: float = field(default=10.0, metadata=bounds(ge=0, le=600))
    encoder_margin_rad: float = field(default=0.05, metadata=bounds(ge=0, le=0.5))
    latch_safe: bool = True
    imu_mode: str = "period_mean"
    threads: int = field(default=1, metadata=bounds(ge=1, le=256))
    guard: GuardConfig | None = None
    edge: EdgeConfig | None = None

    def __post_init__(self) -> None:
        validate_fields(self)
        check_choice("imu_mode", self.imu_mode, MODES)


@dataclass(frozen=True)
class Command:
    """One control step's output.

    Attributes:
        stamp_s: The step's time. status: ``"ok"``, ``"hold"`` or ``"safe"``. reason: why not ok.
        command: Physical command per ``names`` (rad; belt speed in m/s). action: the env-scale action.
        drive: False: stop the belts (every hold and safe step). names: the command components.
        belt_scale: Where the belts drive, the factor on their speed (the tip-over guard's: below 0
            backwards; 1 otherwise).
    """

    stamp_s: float
    status: str
    command: np.ndarray
    action: np.ndarray
    drive: bool
    names: tuple[str, ...]
    reason: str = ""
    belt_scale: float = 1.0
