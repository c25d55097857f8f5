"""A flight of stairs approached at an angle: the left and right tracks meet each riser at different times.

The flight stays where every flight is (its risers across +x, :class:`~flipper_rl.sim.terrain.stairs.StairSpec`);
the robot's start is turned by ``yaw_deg`` instead, which is the same scene seen from the flight. So every
course x of the terrain interface (the features, the floor profile, the goal line, the privileged state's
distances) keeps its meaning: distances across the risers, whatever the robot's heading, and the
privileged yaw is the heading relative to the flight. The belts cannot steer, so the robot drives on
across the flight at its angle: it starts ``start_y_m`` to one side, so that a straight drive from the
start to the goal line stays centred on the flight, and the flight is wide (4 m by default) so that its
side edges are far from that path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flipper_rl.sim.robot import ROBOT_WIDTH_M, TRACK_HALF_LENGTH_M
from flipper_rl.sim.terrain.base import SPLITS, checker_cell, in_split
from flipper_rl.sim.terrain.entries import TerrainEntry, random_entries
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec
from flipper_rl.validation import check_choice, check_number

YAW_LIMITS_DEG = (-35.0, 35.0)
"""Allowed approach angles (deg, positive = the robot heads to the left of +x)."""
PATH_SIDE_ROOM_M = 0.1
"""Room kept between the robot's straight path and each side edge of the flight."""
MIN_CORNER_GAP_M = 0.1
"""Least gap between the first riser and the robot's leading front corner at the start (the start's
largest x jitter, so no corner ever starts on the first step)."""

ANGLED_YAW_DEG = (10.0, 30.0)
"""Range of the approach angle of random angled flights (deg); left or right with even odds."""
ANGLED_STEPS = (3, 8)
"""Steps of a random angled flight: at most 8, so that a 30 deg drive to the goal stays on a 4 m flight."""


@dataclass(frozen=True)
class AngledStairSpec(StairSpec):
    """A :class:`StairSpec` met at ``yaw_deg`` from square (its other fields as there; wider by default).

    Attributes:
        width_m: Width of the flight (m), 4.0 by default (the widest a flight may be).
        yaw_deg: Heading of the robot's start from +x (deg, counter-clockwise, within ``YAW_LIMITS_DEG``):
            the angle between the robot's heading and the normal of the risers. Positive: the right track
            meets each riser first.
    """

    width_m: float = 4.0
    yaw_deg: float = 20.0

    kind = "stairs-yaw"

    def validate(self) -> None:
        """The flight's checks (:meth:`StairSpec.validate`), then the angle's.

        Raises:
            ValueError: Naming the field, its value and what is allowed: ``yaw_deg`` out of
                ``YAW_LIMITS_DEG``, a straight drive to the goal line that would leave the flight's
                side (``yaw_deg`` with ``width_m``), a front corner that starts too near the first
                riser (``yaw_deg`` with ``approach_m``).
        """
        super().validate()
        lo, hi = YAW_LIMITS_DEG
        yaw_deg = check_number("yaw_deg", self.yaw_deg, ge=lo, le=hi)
        object.__setattr__(self, "yaw_deg", float(yaw_deg))  # frozen dataclass
        tan_yaw = abs(math.tan(math.radians(yaw_deg)))
        drift_m = self.goal_x * tan_yaw
        room_m = 2 * (self.width_m / 2 - ROBOT_WIDTH_M / 2 - PATH_SIDE_ROOM_M)
        if drift_m > room_m:
            raise ValueError(
                f"yaw_deg={yaw_deg} with width_m={self.width_m}: a straight drive to the goal line "
                f"({self.goal_x:.2f} m ahead) drifts {drift_m:.2f} m sideways; allowed: at most {room_m:.2f} m "
                f"(|yaw_deg| <= {math.degrees(math.atan(max(room_m, 0.0) / self.goal_x)):.1f} on this flight)")
        cos_yaw, sin_yaw = math.cos(math.radians(yaw_deg)), abs(math.sin(math.radians(yaw_deg)))
        corner_x = TRACK_HALF_LENGTH_M * cos_yaw + ROBOT_WIDTH_M / 2 * sin_yaw
        if self.first_riser_x - corner_x < MIN_CORNER_GAP_M:
            raise ValueError(
                f"approach_m={self.approach_m} with yaw_deg={yaw_deg}: the robot's leading corner starts "
                f"{self.first_riser_x - corner_x:.3f} m from the first riser; allowed: at least {MIN_CORNER_GAP_M} m")

    @property
    def start_yaw_rad(self) -> float:
        return math.radians(self.yaw_deg)

    @property
    def start_y_m(self) -> float:
        """Half the sideways drift of a straight drive to the goal line, to the other side: the path's
        middle is the flight's centre line."""
        return -self.goal_x * math.tan(self.start_yaw_rad) / 2


_RANGES = StairDistribution(num_steps=ANGLED_STEPS)
"""The ascent's ranges of rise, tread and friction ratio, with fewer steps (checked once, here)."""


def random_angled_stairs(rng: np.random.Generator, split: str = "all") -> AngledStairSpec:
    """A flight up from the ascent's ranges (3-8 steps) met at 10-30 deg, left or right.

    The split is a 4 x 4 x 4 x 4 checkerboard over (rise, tread, friction ratio, angle): the ascent's
    cells with the angle as a fourth axis; the side (left or right) is drawn apart, as a curb's up or down.
    """
    check_choice("split", split, SPLITS)
    while True:  # rejection sampling: half the draws are kept on average
        rise = float(rng.uniform(*_RANGES.rise_m))
        tread = float(rng.uniform(*_RANGES.tread_m))
        ratio = float(rng.uniform(*_RANGES.friction_ratio))
        num_steps = int(rng.integers(_RANGES.num_steps[0], _RANGES.num_steps[1] + 1))
        yaw_deg = float(rng.uniform(*ANGLED_YAW_DEG))
        left = bool(rng.random() < 0.5)
        if in_split(split, _RANGES.cell_parity(rise, tread, ratio), checker_cell(yaw_deg, ANGLED_YAW_DEG)):
            return AngledStairSpec(num_steps=num_steps, rise_m=rise, tread_m=tread, friction=ratio * rise / tread,
                                   yaw_deg=yaw_deg if left else -yaw_deg)


ANGLED_TERRAINS: dict[str, TerrainEntry] = {
    "stairs-yaw": TerrainEntry("stairs-yaw", "the standard flight met at 20 deg (4 m wide)", spec=AngledStairSpec()),
    **random_entries("stairs-yaw-", "stairs-yaw", "flights up met at 10-30 deg, left or right (the ascent's "
                     "rise, tread and friction, 3-8 steps, 4 m wide)", random_angled_stairs),
}
"""The angled flights' names in the catalogue."""
