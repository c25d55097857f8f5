"""The sections a course is built from: level floor, flights of stairs up or down, curbs, ramps.

Each section checks its own fields when made; a :class:`~flipper_rl.sim.terrain.course.CourseSpec`
places them in a row along the drive direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flipper_rl.sim.terrain.base import LIMITS, MAX_SLOPE_DEG
from flipper_rl.validation import check_bool, check_number

CURB_LIMITS_M = (0.05, 0.49)
"""Allowed curb heights (m): a single step may rise above a flight's ``LIMITS["rise_m"]`` (the random
curbs stop at 0.25 m), for the steps built too high for the chair on purpose
(:mod:`~flipper_rl.sim.terrain.beyond`); 0.49 m on a curb's tread is 58.5 deg, within ``MAX_SLOPE_DEG``."""
CURB_TREAD_M = 0.30
"""Floor after a curb that belongs to the curb's feature: where the scripted controller's
crest phase ends (a curb is a one-step flight with this tread)."""
RAMP_SLOPE_LIMITS_DEG = (2.0, 35.0)
"""Allowed ramp slopes (deg)."""
RAMP_LENGTH_LIMITS_M = (0.3, 6.0)
"""Allowed ramp lengths along x (m)."""
FLAT_LIMITS_M = (0.1, 6.0)
"""Allowed lengths of a flat section (m)."""


@dataclass(frozen=True)
class Flat:
    """Level floor.

    Attributes:
        length_m: Length along x (m).
    """

    length_m: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "length_m", check_number("length_m", self.length_m, ge=FLAT_LIMITS_M[0],
                                                          le=FLAT_LIMITS_M[1]))


@dataclass(frozen=True)
class Flight:
    """A straight flight of equal steps, going up or down.

    Up: ``num_steps`` times (riser, tread); down: ``num_steps`` times (tread, drop), the mirror
    image. The section is ``num_steps * tread_m`` long either way.

    Attributes:
        num_steps: Number of risers.
        rise_m: Height of each step (m): within ``LIMITS["rise_m"]``, a single step up to ``CURB_LIMITS_M[1]``.
        tread_m: Depth of each step (m).
        down: Descend instead of climb.
    """

    num_steps: int = 6
    rise_m: float = 0.17
    tread_m: float = 0.29
    down: bool = False

    def __post_init__(self) -> None:
        for name in ("num_steps", "rise_m", "tread_m"):
            lo, hi = LIMITS[name]
            if name == "rise_m" and self.num_steps == 1:  # a single step: a curb, up to the curbs' limit
                hi = CURB_LIMITS_M[1]
            object.__setattr__(self, name, check_number(name, getattr(self, name), ge=lo, le=hi,
                                                        integer=name == "num_steps"))
        object.__setattr__(self, "down", check_bool("down", self.down))
        slope = math.degrees(math.atan2(self.rise_m, self.tread_m))
        if slope > MAX_SLOPE_DEG:
            raise ValueError(f"rise_m={self.rise_m} with tread_m={self.tread_m} gives a {slope:.1f} deg flight; "
                             f"allowed slope is at most {MAX_SLOPE_DEG} deg")


def curb(height_m: float, down: bool = False) -> Flight:
    """A single step up or down (a one-step :class:`Flight`), ``height_m`` within ``CURB_LIMITS_M``."""
    height_m = check_number("height_m", height_m, ge=CURB_LIMITS_M[0], le=CURB_LIMITS_M[1])
    return Flight(num_steps=1, rise_m=height_m, tread_m=CURB_TREAD_M, down=down)


@dataclass(frozen=True)
class Ramp:
    """A plane slope, up or down.

    Attributes:
        slope_deg: Inclination (deg).
        length_m: Length along x (m).
        down: Descend instead of climb.
    """

    slope_deg: float = 15.0
    length_m: float = 2.0
    down: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "slope_deg", check_number("slope_deg", self.slope_deg,
                                                           ge=RAMP_SLOPE_LIMITS_DEG[0], le=RAMP_SLOPE_LIMITS_DEG[1]))
        object.__setattr__(self, "length_m", check_number("length_m", self.length_m,
                                                          ge=RAMP_LENGTH_LIMITS_M[0], le=RAMP_LENGTH_LIMITS_M[1]))
        object.__setattr__(self, "down", check_bool("down", self.down))

    @property
    def rise_m(self) -> float:
        return self.length_m * math.tan(math.radians(self.slope_deg))


SECTION_TYPES = (Flat, Flight, Ramp)
"""The section types a course accepts."""
