"""A side slope: ground tilted about the direction of travel, one track always higher than the other.

:class:`SideSlopeSpec` is one plane slab, rolled by ``slope_deg`` about x, its lower long edge on the
floor (z = 0) and its centre line y = 0 at ``start_height_m``; it reaches 1.5 m behind the start and
1 m past the goal line. The robot starts on it, rolled with it (the terrain's ``start_roll_rad``), and
drives along +x; the belts cannot steer, so gravity turns it and it drifts downhill, where the slab
meets the floor (no drop on that side; on the high side the slab ends in a wall).

Its terrain interface: :meth:`SideSlopeSpec.floor_height` is the plane under (x, y), so the privileged
height above the floor is the chassis' own wherever it drifts; the goal counts when the chassis centre
crosses the goal line above the lowest surface under that line (the floor, ``goal_height_m`` = 0), since
a robot that drifted downhill is below the centre line's height. Its one feature is the slope's run
(``num_steps`` 0 as a ramp, ``rise_m`` 0 along x, ``slope_rad`` 0: it is no climb), ending where the
slab ends, so the scripted controller and the privileged state treat it as level ground to cross.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from flipper_rl.sim.robot import TRACK_HALF_LENGTH_M
from flipper_rl.sim.terrain.base import LIMITS, SPLITS, Feature, checker_cell, in_split
from flipper_rl.sim.terrain.course import REAR_PLATFORM_M
from flipper_rl.sim.terrain.entries import TerrainEntry, random_entries
from flipper_rl.sim.terrain.one_side import SIDES
from flipper_rl.validation import check_choice, check_number

SIDE_SLOPE_LIMITS_DEG = (2.0, 30.0)
"""Allowed side slopes (deg)."""
SLOPE_RUN_LIMITS_M = (1.0, 6.0)
"""Allowed runs from the front of the tracks at the start to the goal line (m)."""
RUN_OUT_M = 1.0
"""Slab past the goal line: the chassis centre crosses the goal before the front of the tracks nears the end."""
SLAB_THICKNESS_M = 0.1
"""How far the slab's underside reaches below the floor under its high edge."""

SIDE_SLOPE_DEG = (5.0, 25.0)
"""Slope range of random side slopes (deg)."""
SIDE_SLOPE_RUN_M = (2.0, 4.0)
"""Run range of random side slopes (m)."""
SIDE_SLOPE_FRICTION_RATIO = (1.2, 2.0)
"""Friction / tan(slope) of random side slopes: under 1 a track slides down the slope standing still;
the range keeps it on the slope at rest, so that what moves it downhill is driving across it."""


@dataclass(frozen=True)
class SideSlopeSpec:
    """A plane side slope, crossed along +x.

    Attributes:
        slope_deg: Inclination of the ground about x (deg), within ``SIDE_SLOPE_LIMITS_DEG``.
        side: Which side is up, as the robot sees it at the start: ``"left"`` (+y) or ``"right"``.
        run_m: From the front of the tracks at the start to the goal line (m).
        width_m: Width of the slab (m): its horizontal extent across the slope.
        friction: Sliding friction coefficient of every surface.
    """

    slope_deg: float = 15.0
    side: str = "left"
    run_m: float = 3.0
    width_m: float = 3.0
    friction: float = 0.65

    kind = "side-slope"
    start_y_m = 0.0
    start_yaw_rad = 0.0

    def __post_init__(self) -> None:
        """Raise ValueError naming the first bad field, its value and its allowed range."""
        lo, hi = SIDE_SLOPE_LIMITS_DEG
        object.__setattr__(self, "slope_deg", float(check_number("slope_deg", self.slope_deg, ge=lo, le=hi)))
        object.__setattr__(self, "side", check_choice("side", self.side, SIDES))
        lo, hi = SLOPE_RUN_LIMITS_M
        object.__setattr__(self, "run_m", float(check_number("run_m", self.run_m, ge=lo, le=hi)))
        for name in ("width_m", "friction"):
            lo, hi = LIMITS[name]
            object.__setattr__(self, name, float(check_number(name, getattr(self, name), ge=lo, le=hi)))

    @property
    def _rise_per_m(self) -> float:
        """Height gained per metre of +y (negative when the right side is up)."""
        sign = 1.0 if self.side == "left" else -1.0
        return sign * math.tan(math.radians(self.slope_deg))

    @property
    def start_roll_rad(self) -> float:
        """The robot starts rolled with the ground (positive: its left side up)."""
        return math.atan(self._rise_per_m)

    @property
    def start_height_m(self) -> float:
        """Height of the centre line: half the slab's rise across its width."""
        return self.width_m / 2 * abs(self._rise_per_m)

    @property
    def goal_x(self) -> float:
        return TRACK_HALF_LENGTH_M + self.run_m

    @property
    def end_x(self) -> float:
        """Course x where the slab ends."""
        return self.goal_x + RUN_OUT_M

    goal_height_m = 0.0

    def floor_height(self, x_m: float, y_m: float = 0.0) -> float:
        """Height of the surface under (``x_m``, ``y_m``): the plane over the slab, the floor beyond it."""
        if not (-REAR_PLATFORM_M <= x_m <= self.end_x and abs(y_m) <= self.width_m / 2):
            return 0.0
        return self.start_height_m + y_m * self._rise_per_m

    def progress(self, x_m: float) -> float:
        """Share of the way from the start to the goal line at course position ``x_m``, 0..1."""
        return float(min(max(x_m / self.goal_x, 0.0), 1.0))

    def features(self) -> tuple[Feature, ...]:
        """The slope's run as one level obstacle, from the front of the tracks at the start to the slab's end."""
        return (Feature(up=True, x_start=TRACK_HALF_LENGTH_M, x_end=self.end_x, slope_rad=0.0, rise_m=0.0,
                        tread_m=self.end_x - TRACK_HALF_LENGTH_M, num_steps=0),)

    def to_dict(self) -> dict:
        return asdict(self)

    def mjcf(self) -> str:
        """Worldbody MJCF: the floor plane, the rolled slab and the goal site."""
        fr = f"{self.friction:.4f} 0.005 0.0001"
        roll = self.start_roll_rad
        x0, x1 = -REAR_PLATFORM_M, self.end_x
        half_across = self.width_m / 2 / math.cos(roll)  # the slab's top face, measured along the slope
        # Thick enough that its underside is below the floor under the high edge: solid seen from any side.
        thick = 2 * self.start_height_m / math.cos(roll) + SLAB_THICKNESS_M
        normal_y, normal_z = -math.sin(roll), math.cos(roll)  # the top face's normal
        cy, cz = -normal_y * thick / 2, self.start_height_m - normal_z * thick / 2
        hw = self.width_m / 2
        return "\n    ".join([
            f'<geom name="floor" type="plane" size="0 0 0.05" material="floor" friction="{fr}" class="terrain"/>',
            f'<geom name="side_slope" type="box" pos="{(x0 + x1) / 2:.5f} {cy:.5f} {cz:.5f}" '
            f'axisangle="1 0 0 {math.degrees(roll):.5f}" size="{(x1 - x0) / 2:.5f} {half_across:.5f} '
            f'{thick / 2:.5f}" friction="{fr}" material="stair_a" class="terrain"/>',
            f'<site name="goal" pos="{self.goal_x:.5f} 0 {self.start_height_m + 0.005:.5f}" type="box" '
            f'size="0.02 {hw:.5f} 0.005" axisangle="1 0 0 {math.degrees(roll):.5f}" rgba="0.1 0.9 0.2 0.8"/>',
        ])


def random_side_slope(rng: np.random.Generator, split: str = "all") -> SideSlopeSpec:
    """A side slope of 5-25 deg (left or right side up, even odds), a 2-4 m run, friction 1.2-2 x tan(slope).

    The split is a 4 x 4 x 4 checkerboard over (slope, run, friction ratio); the side is drawn apart.
    """
    check_choice("split", split, SPLITS)
    while True:  # rejection sampling: half the draws are kept on average
        slope = float(rng.uniform(*SIDE_SLOPE_DEG))
        run = float(rng.uniform(*SIDE_SLOPE_RUN_M))
        ratio = float(rng.uniform(*SIDE_SLOPE_FRICTION_RATIO))
        side = SIDES[int(rng.integers(len(SIDES)))]
        if in_split(split, checker_cell(slope, SIDE_SLOPE_DEG), checker_cell(run, SIDE_SLOPE_RUN_M),
                    checker_cell(ratio, SIDE_SLOPE_FRICTION_RATIO)):
            return SideSlopeSpec(slope_deg=slope, side=side, run_m=run,
                                 friction=ratio * math.tan(math.radians(slope)))


SIDE_SLOPE_TERRAINS: dict[str, TerrainEntry] = {
    "side-slope": TerrainEntry("side-slope", "a 15 deg side slope, left side up, 3 m to the goal, friction 0.65",
                               spec=SideSlopeSpec()),
    **random_entries("side-slope-", "side-slope", "side slopes of 5-25 deg, left or right side up, 2-4 m, "
                     "friction 1.2-2 x tan(slope)", random_side_slope),
}
"""The side slopes' names in the catalogue."""
