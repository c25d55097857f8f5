"""The parts the stairs env is built from, each a frozen dataclass that checks itself.

An env is described part by part, as Isaac Lab's manager-based envs describe theirs (scene,
observations, actions, rewards, terminations, events): where it runs (:class:`TerrainPart`), which
chair carries which passenger (:class:`ChairPart`), what it senses (:class:`SensorsPart`), what the
agent sets (:class:`ActionsPart`), how time advances (:class:`TimingPart`), how an episode starts and
ends (:class:`EpisodePart`), what is drawn per episode (:class:`RandomizationPart`) and how it is drawn
on screen (:class:`RenderPart`). The reward part is
:class:`~flipper_rl.sim.rewards.RewardWeights`, in the simulation layer with the terms it weights.

Each field is named as the env keyword that sets it (``gym.make(ID, belt_speed_mps=0.3)`` sets
``ActionsPart.belt_speed_mps``), so a bad value raises the same ValueError, naming the keyword, the
value and what is allowed, however it was given. Checks that need two parts (a comfort reward and
the physics step, an action delay and the control step, a seat action and the robot's seat) are the
env spec's (:class:`~flipper_rl.envs.spec.FlipperEnvSpec`). The ranges: :mod:`flipper_rl.envs.options`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flipper_rl.envs.actions import check_actions
from flipper_rl.envs.options import (
    RENDER_PX_LIMITS,
    check_robot,
    check_start_jitter,
    check_terrain,
    check_timing,
)
from flipper_rl.envs.perturbed import check_randomization
from flipper_rl.envs.steering import STEERING
from flipper_rl.sim.robot_description import RobotDescription
from flipper_rl.sim.robot_passenger import check_passenger_kg
from flipper_rl.sim.sensors import DepthCameraSpec, ImuSpec
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec
from flipper_rl.validation import check_bool, check_choice, check_instance, check_number, check_typed


def _set(part: Any, **values: Any) -> None:
    """Store checked (normalised) values on a frozen part, in ``__post_init__``."""
    for name, value in values.items():
        object.__setattr__(part, name, value)


def _derived() -> Any:
    """A field computed by the part's checks: not an argument, not compared, not in the JSON form."""
    return field(init=False, repr=False, compare=False)


@dataclass(frozen=True)
class TerrainPart:
    """Where an episode runs.

    Attributes:
        terrain: A terrain name (``flipper-rl terrains``), a StairSpec or a CourseSpec.
        distribution: None, or the StairDistribution the random flights up draw from.
        resolved_distribution: ``distribution``, or the default one restricted to the terrain's split.
    """

    terrain: str | StairSpec | CourseSpec = "standard"
    distribution: StairDistribution | None = None
    resolved_distribution: StairDistribution = _derived()

    def __post_init__(self) -> None:
        _set(self, resolved_distribution=check_terrain(self.terrain, self.distribution))


@dataclass(frozen=True)
class ChairPart:
    """The robot and its passenger.

    Attributes:
        robot: A preset name (``flipper-rl robots``), a ``.toml`` robot file, a ``.urdf`` / ``.xacro``
            file (with ``robot_map``) or a RobotDescription.
        robot_map: None, or the map file a URDF or xacro ``robot`` is imported with (docs/robots.md):
            a path, so that run configs and the robustness matrix's workers carry it as plain data.
        passenger_kg: None (the description's passenger) or 0.1-200 kg.
        passenger_com_above_seat_m: None (the description's) or 0-1 m above the seat pan.
        description: The loaded robot description.
        passenger_com_dz_m: The passenger's centre of mass as a shift from the description's own.
    """

    robot: str | RobotDescription = "b-free"
    robot_map: str | None = None
    passenger_kg: float | None = None
    passenger_com_above_seat_m: float | None = None
    description: RobotDescription = _derived()
    passenger_com_dz_m: float = _derived()

    def __post_init__(self) -> None:
        desc = check_robot(self.robot, self.robot_map)
        kg = self.passenger_kg
        com = self.passenger_com_above_seat_m
        _set(self, description=desc,
             # the bounds any passenger may have; the robot's and a policy's ranges are the CLI's check
             passenger_kg=None if kg is None else check_passenger_kg(desc, kg, allow_outside_range=True),
             passenger_com_above_seat_m=None if com is None else check_number(
                 "passenger_com_above_seat_m", com, ge=0.0, le=1.0))
        # Kept as a shift from the description's own seated centre of mass (what the model holds).
        dz = 0.0 if com is None else self.passenger_com_above_seat_m - desc.passenger.com_above_seat_m
        _set(self, passenger_com_dz_m=dz)


@dataclass(frozen=True)
class ActionsPart:
    """What the agent sets, and what the chair does on its own.

    Attributes:
        actions: ``("flippers",)``, optionally with ``"seat"`` and / or ``"speed"``
            (:mod:`flipper_rl.envs.actions`).
        belt_speed_mps: The belts' drive speed, 0-1 m/s (the speed action scales it).
        seat_levelling: On a robot whose seat pitches, without the seat action: the chair keeps the
            seat level itself (True) or holds it at 0.
        steering: Who steers: ``"none"`` (the belts run together, so a heading error carries the chair
            sideways, as every env has done) or ``"centre-line"`` (a driver, as the person at a chair's
            joystick would, steers it towards the terrain's centre line: :mod:`flipper_rl.envs.steering`).
    """

    actions: tuple[str, ...] = ("flippers",)
    belt_speed_mps: float = 0.2
    seat_levelling: bool = True
    steering: str = "none"

    def __post_init__(self) -> None:
        check_actions(self.actions, seat_pitches=True)  # the names; the robot's seat is the spec's check
        _set(self, actions=tuple(self.actions),
             belt_speed_mps=check_number("belt_speed_mps", self.belt_speed_mps, ge=0.0, le=1.0),
             seat_levelling=check_bool("seat_levelling", self.seat_levelling),
             steering=check_choice("steering", self.steering, STEERING))


@dataclass(frozen=True)
class SensorsPart:
    """What the agent observes.

    Attributes:
        imu: None (the default IMU) or an ImuSpec.
        camera: None (the paper's 34 x 34 camera) or a DepthCameraSpec, for both cameras.
        proprioception: Add the ``proprio`` entry (flipper angles, previous action).
        privileged: Add the ``privileged`` entry (simulator state, for critics and teachers only).
    """

    imu: ImuSpec | None = None
    camera: DepthCameraSpec | None = None
    proprioception: bool = False
    privileged: bool = False

    def __post_init__(self) -> None:
        check_instance("imu", self.imu, ImuSpec, optional=True)
        check_instance("camera", self.camera, DepthCameraSpec, optional=True)
        _set(self, proprioception=check_bool("proprioception", self.proprioception),
             privileged=check_bool("privileged", self.privileged))

    @property
    def camera_spec(self) -> DepthCameraSpec:
        """The cameras' intrinsics (the default where none is given)."""
        return self.camera or DepthCameraSpec()


@dataclass(frozen=True)
class TimingPart:
    """How time advances.

    Attributes:
        control_dt_s: The control step, 0.01-2 s, a whole multiple of ``physics_dt_s``.
        physics_dt_s: The physics step, 1e-4-0.01 s.
        imu_samples_per_step: IMU samples averaged per control step, 1 to its physics steps.
        n_substeps: Physics steps per control step.
        chunks: Physics steps between IMU samples (as even as the division allows).
    """

    control_dt_s: float = 0.25
    physics_dt_s: float = 0.0025
    imu_samples_per_step: int = 4
    n_substeps: int = _derived()
    chunks: tuple[int, ...] = _derived()

    def __post_init__(self) -> None:
        control = check_number("control_dt_s", self.control_dt_s, ge=0.01, le=2.0)
        physics = check_number("physics_dt_s", self.physics_dt_s, ge=1e-4, le=0.01)
        n_substeps, chunks = check_timing(control, physics, self.imu_samples_per_step)
        _set(self, control_dt_s=control, physics_dt_s=physics, imu_samples_per_step=len(chunks),
             n_substeps=n_substeps, chunks=tuple(chunks))


@dataclass(frozen=True)
class EpisodePart:
    """How an episode starts (the start pose's jitter) and when the chair counts as flipped.

    Attributes:
        flip_tilt_deg: Tilt of the chassis from upright that ends the episode as a flip, 30-180 deg.
        start_x_jitter_m: 0-0.1 m along the approach.
        start_y_jitter_m: 0-0.05 m sideways.
        start_yaw_jitter_deg: 0-30 deg of heading.
    """

    flip_tilt_deg: float = 90.0
    start_x_jitter_m: float = 0.1
    start_y_jitter_m: float = 0.05
    start_yaw_jitter_deg: float = 3.0

    def __post_init__(self) -> None:
        flip = check_number("flip_tilt_deg", self.flip_tilt_deg, ge=30.0, le=180.0)
        x_m, y_m, yaw_deg = check_start_jitter(self.start_x_jitter_m, self.start_y_jitter_m, self.start_yaw_jitter_deg)
        _set(self, flip_tilt_deg=flip, start_x_jitter_m=x_m, start_y_jitter_m=y_m, start_yaw_jitter_deg=yaw_deg)

    @property
    def start_jitter(self) -> tuple[float, float, float]:
        """``(x_m, y_m, yaw_rad)``: the half-widths of the uniform start-pose draws."""
        return self.start_x_jitter_m, self.start_y_jitter_m, float(np.radians(self.start_yaw_jitter_deg))


@dataclass(frozen=True)
class RandomizationPart:
    """What is drawn anew every episode (docs/robustness.md).

    Attributes:
        randomization: None, a preset name of :data:`~flipper_rl.sim.randomization.RANDOMIZATIONS`
            optionally with a split (``"full:train"``), or a DomainRandomization.
    """

    randomization: Any = None
    resolved: Any = _derived()
    """The DomainRandomization it names (None: none)."""

    def __post_init__(self) -> None:
        # np.inf: its longest delay against the control step is the spec's check (it needs the timing part)
        _set(self, resolved=check_randomization(self.randomization, np.inf))


@dataclass(frozen=True)
class RenderPart:
    """The chase camera's image size (``render_mode`` is the env's own argument, as in Gymnasium).

    Attributes:
        render_width: 16-4096 px.
        render_height: 16-4096 px.
    """

    render_width: int = 640
    render_height: int = 480

    def __post_init__(self) -> None:
        _set(self, render_width=check_typed("render_width", int, self.render_width, RENDER_PX_LIMITS),
             render_height=check_typed("render_height", int, self.render_height, RENDER_PX_LIMITS))
