"""What every terrain shares: the limits on its geometry, its obstacles, its splits and its interface.

A terrain is any object that satisfies :class:`TerrainSpec`: today a flight of stairs
(:class:`~flipper_rl.sim.terrain.stairs.StairSpec`, also approached at an angle:
:class:`~flipper_rl.sim.terrain.angled.AngledStairSpec`), a course of sections
(:class:`~flipper_rl.sim.terrain.course.CourseSpec`, also raised under one track only:
:class:`~flipper_rl.sim.terrain.one_side.OneSideCourse`) or a side slope
(:class:`~flipper_rl.sim.terrain.side_slope.SideSlopeSpec`) or a course with a rough heightfield patch
(:class:`~flipper_rl.sim.terrain.rough.RoughCourse`). The env, the scene, the privileged state and
the scripted controller read a terrain only through that interface (and the scene, where a terrain has
one, its ``mjcf_assets()``: the heightfield's asset, which the worldbody cannot hold). Course coordinates: the robot
starts at x = 0 facing +x (offset by the terrain's ``start_y_m``, turned by its ``start_yaw_rad`` and
rolled by its ``start_roll_rad``: all 0 but on an angled flight and a side slope), the terrain is centred
on y = 0 and its lowest surface is the floor z = 0. Every x of the interface is a course x, whatever the
robot's heading.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from flipper_rl.sim.robot import ROBOT_WIDTH_M

NOSING_RADIUS_M = 0.01
"""Radius of the rounded step edges."""
MAX_SLOPE_DEG = 59.0
"""Steepest flight accepted, about the steepest the rise and tread limits allow (0.25 m on 0.15 m is
59.04 deg). Building codes stop near 42 deg and the climbable kinds draw at most 38.7 deg; the flights
built too steep for the chair on purpose (:mod:`~flipper_rl.sim.terrain.beyond`) reach 58 deg. A single
step's slope is its rise over its tread (a curb's: the 0.30 m of floor after it)."""

# Allowed ranges, inclusive: (low, high). Checked by StairSpec.validate(), and for the fields they share by
# the course sections and CourseSpec.
LIMITS: dict[str, tuple[float, float]] = {
    "num_steps": (1, 20),
    "rise_m": (0.02, 0.25),
    "tread_m": (0.15, 0.60),
    "width_m": (ROBOT_WIDTH_M + 0.1, 4.0),
    "approach_m": (0.1, 5.0),
    "landing_m": (0.8, 5.0),
    "goal_distance_m": (0.3, 4.5),
    "friction": (0.05, 2.0),
}

SPLITS = ("all", "train", "heldout")
"""Splits of every random terrain: all of its draws, or one colour of its checkerboard of cells."""


def checker_cell(value: float, lo_hi: tuple[float, float]) -> int:
    """Which quarter (0-3) of the range ``lo_hi`` holds ``value``: one axis of a split's checkerboard."""
    lo, hi = lo_hi
    return min(int((value - lo) / (hi - lo) * 4), 3)


def in_split(split: str, *cells: int) -> bool:
    """Whether a draw whose parameters fall in ``cells`` (:func:`checker_cell` of each) belongs to ``split``:
    every draw for ``"all"``, one colour of the checkerboard for ``"train"``, the other for ``"heldout"``."""
    return split == "all" or (sum(cells) % 2) == (1 if split == "train" else 0)


@dataclass(frozen=True)
class Feature:
    """One obstacle of a terrain, for the scripted controller and the privileged state.

    Attributes:
        up: Climbs (True) or descends (False).
        x_start: Course x where it starts: the first riser or drop, or the foot / top of a ramp (m).
        x_end: Course x where it ends: one tread past the last riser going up, the last drop
            going down, the end of a ramp (m).
        slope_rad: Inclination of the flight (atan(rise / tread)) or of the ramp (rad).
        rise_m: Height change per step (per ramp), negative going down (m).
        tread_m: Tread of the flight (the ramp's length along x) (m).
        num_steps: Steps of the flight (0 for a ramp).
    """

    up: bool
    x_start: float
    x_end: float
    slope_rad: float
    rise_m: float
    tread_m: float
    num_steps: int


@runtime_checkable
class TerrainSpec(Protocol):
    """The read-only interface of a terrain: all that the env, the scene, the privileged state, the
    scripted controller and the evaluation read from one.

    ``isinstance(obj, TerrainSpec)`` checks only that every member is present, not their types.
    ``goal_x`` keeps its historic name; like every x here it is a course position in metres.
    """

    @property
    def kind(self) -> str:
        """Label of the terrain (``"stairs-up"``, ``"stairs-down"``, ``"curb"``, ``"ramp"``, ``"mixed"``, ...)."""

    @property
    def friction(self) -> float:
        """Sliding friction coefficient of every surface of the terrain."""

    @property
    def start_height_m(self) -> float:
        """Height of the surface the robot starts on (m)."""

    @property
    def start_y_m(self) -> float:
        """Sideways offset of the robot's start from y = 0 (m); 0 on every terrain but an angled flight."""

    @property
    def start_yaw_rad(self) -> float:
        """Heading of the robot's start from +x (rad, counter-clockwise); 0 on every terrain but an angled
        flight, where it is the angle at which the robot meets the risers."""

    @property
    def start_roll_rad(self) -> float:
        """Roll of the robot's start (rad, positive: left side up), that of the ground it starts on; 0 on
        every terrain but a side slope."""

    @property
    def goal_x(self) -> float:
        """Course x of the goal line (m): reached when the chassis centre crosses it."""

    @property
    def goal_height_m(self) -> float:
        """Height of the surface under the goal line (m): the chassis centre must be above it."""

    def floor_height(self, x_m: float, y_m: float = 0.0) -> float:
        """Height of the terrain surface under course position (``x_m``, ``y_m``) (m); ``y_m`` matters on a
        side slope and a rough patch only (a profile terrain is the same across its width; a one-side
        course gives the two sides' mean)."""

    def features(self) -> tuple[Feature, ...]:
        """The obstacles in driving order (at least one)."""

    def mjcf(self) -> str:
        """Worldbody MJCF of the terrain: its geoms and the ``goal`` site."""
