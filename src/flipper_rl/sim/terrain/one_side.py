"""A course raised under one track only: the other track stays on the floor, so the chassis rolls.

:class:`OneSideCourse` is a :class:`~flipper_rl.sim.terrain.course.CourseSpec` whose raised pieces (its
columns, curbs, ramps) span one half of its width, from the centre line y = 0 to the left (+y) or the
right (-y) side; the other half is the floor plane. The centre line is 0.17 m (``markhor``) to 0.21 m
(``b-free``) from each track's inner edge (half the gauge less half a track), and the chassis, 0.08-0.14 m
above the ground on the preset robots, clears the raised half's inner edge while it rolls on every step
the random kind draws (up to 0.20 m). Its random kind, ``side-step``, is a strip under one track: a curb
up, a flat top and a curb down, the goal on the floor beyond.

Its terrain interface, where a full-width course's would be ambiguous: :meth:`OneSideCourse.floor_height`
is the mean of the two sides (the height of the middle of a plane laid on both tracks' ground), so the
privileged height above the floor stays the chassis' own height; the features are the profile's
(rise positive going up the step under one track, negative coming down it), so the privileged obstacle
and the scripted controller's phases are those of a curb up then a curb down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flipper_rl.sim.terrain.base import SPLITS, checker_cell, in_split
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.entries import TerrainEntry, random_entries
from flipper_rl.sim.terrain.sections import CURB_TREAD_M, FLAT_LIMITS_M, Flat, curb
from flipper_rl.validation import check_choice, check_number

SIDES = ("left", "right")
"""Which half of the course is raised, as the robot sees it at the start (left = +y)."""

SIDE_STEP_HEIGHT_M = (0.05, 0.20)
"""Height range of random side steps (m): 0.20 m under one track of ``b-free`` rolls it 20 deg."""
SIDE_STEP_TOP_M = (1.2, 2.4)
"""Length range of a random side step's top (m, along x, its curbs' treads included)."""
SIDE_STEP_FRICTION = (0.55, 0.95)
"""Friction range of random side steps (the curbs')."""


@dataclass(frozen=True)
class OneSideCourse(CourseSpec):
    """A :class:`CourseSpec` whose profile is raised under one track only (its fields as there).

    Attributes:
        side: ``"left"`` (+y) or ``"right"`` (-y): the half of the width that the profile raises.
        kind: A label for tables (``"side-step"`` by default).
    """

    kind: str = "side-step"
    side: str = "left"

    def __post_init__(self) -> None:
        """The course's checks, then the side's.

        Raises:
            ValueError: Naming the field: ``side`` not in ``SIDES``; ``sections`` whose profile does not
                start on the floor (both tracks must start on the same level: the robot is put down level).
        """
        super().__post_init__()
        object.__setattr__(self, "side", check_choice("side", self.side, SIDES))
        start_m = self._shape[0][0].z0
        if start_m != 0.0:
            raise ValueError(f"sections start {start_m:.3f} m above the floor on a one-side course; allowed: "
                             "sections that start at the floor (a first obstacle going up)")

    def floor_height(self, x_m: float, y_m: float = 0.0) -> float:
        """Mean height of the two sides under course position ``x_m`` (m): the profile's over 2, at every
        ``y_m`` (what the chassis between the two tracks rides over)."""
        return super().floor_height(x_m) / 2

    @property
    def start_height_m(self) -> float:
        return 0.0

    @property
    def goal_height_m(self) -> float:
        return super().goal_height_m / 2

    def to_dict(self) -> dict:
        return {**super().to_dict(), "side": self.side}

    def mjcf(self) -> str:
        """The course's MJCF with its raised pieces over the ``side`` half only."""
        half_m = self.width_m / 2
        return self._mjcf(0.0, half_m) if self.side == "left" else self._mjcf(-half_m, 0.0)


def side_step(height_m: float, top_m: float, side: str, friction: float = 0.65) -> OneSideCourse:
    """A strip ``height_m`` high and ``top_m`` long under the ``side`` track, 0.6 m ahead of the start.

    Raises:
        ValueError: ``height_m`` outside the curbs' limits, ``top_m`` not the two curbs' treads and a
            ``Flat`` between them, ``side`` not in ``SIDES`` (naming the field).
    """
    # The top is the two curbs' treads and a Flat between them, within the Flat's limits.
    top_m = check_number("top_m", top_m, ge=2 * CURB_TREAD_M + FLAT_LIMITS_M[0], le=2 * CURB_TREAD_M + FLAT_LIMITS_M[1])
    flat = Flat(top_m - 2 * CURB_TREAD_M)
    return OneSideCourse((Flat(0.6), curb(height_m), flat, curb(height_m, down=True), Flat(1.5)),
                         friction=friction, side=side)


def random_side_step(rng: np.random.Generator, split: str = "all") -> OneSideCourse:
    """A step under one track (left or right, even odds), 0.05-0.20 m high, its top 1.2-2.4 m long.

    The split is a 4 x 4 x 4 checkerboard over (height, top length, friction); the side is drawn apart.
    """
    check_choice("split", split, SPLITS)
    while True:  # rejection sampling: half the draws are kept on average
        height = float(rng.uniform(*SIDE_STEP_HEIGHT_M))
        top = float(rng.uniform(*SIDE_STEP_TOP_M))
        friction = float(rng.uniform(*SIDE_STEP_FRICTION))
        side = SIDES[int(rng.integers(len(SIDES)))]
        if in_split(split, checker_cell(height, SIDE_STEP_HEIGHT_M), checker_cell(top, SIDE_STEP_TOP_M),
                    checker_cell(friction, SIDE_STEP_FRICTION)):
            return side_step(height, top, side, friction)


ONE_SIDE_TERRAINS: dict[str, TerrainEntry] = {
    "side-step": TerrainEntry("side-step", "a 0.12 m step under the left track only, its top 1.8 m long, "
                              "friction 0.65", spec=side_step(0.12, 1.8, "left")),
    **random_entries("side-step-", "side-step", "steps under one track (left or right), 0.05-0.20 m high, "
                     "top 1.2-2.4 m, friction 0.55-0.95", random_side_step),
}
"""The one-side courses' names in the catalogue."""
