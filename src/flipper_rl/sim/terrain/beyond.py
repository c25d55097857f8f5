"""Ground the tracked chair cannot climb, built so on purpose: flights too slippery, flights too steep,
single steps too high.

On such ground success is impossible, so what is measured is whether the chair stops short of it
without tipping over (docs/carry-beyond.md). Each kind is an existing generator with other ranges: the
flights are :class:`~flipper_rl.sim.terrain.stairs.StairDistribution` draws (kind ``stairs-up``, on
``FlipperStairs-v0``), the step a curb up as :func:`~flipper_rl.sim.terrain.catalogue.random_curb` lays
it (kind ``curb``). Each has the three random names of every kind (``-random``, ``-train``, ``-heldout``),
its split a checkerboard of cells over its ranges as there.

Where each range starts (``benchmarks/beyond_limits.py``, record ``docs/carry-beyond-limits.json``: 6
episodes a point on ``tracked-chair-cushion`` with every lever at the 1.25 ms step, 80 and 120 kg):

- slippery: on 30 and 39 deg flights the scripted controller climbs none of 12 at friction 1.0 x tan(slope)
  and all 12 at 1.05; on a 19 deg flight none at 1.0, 2 of 12 at 1.1. Under 1 no track climbs a slope
  whose nosings it lies on, whatever its flippers do; the range, 0.5-0.95, is under 1 everywhere.
- steep (grip 1.1 x tan(slope)): with 80 kg it climbs 44-48 deg flights (6 of 6 each), 50 deg in 2 of 6
  and none from 52 deg; with 120 kg 3 of 6 at 46 deg (0.18 m rise), 2 of 6 at 44 deg (0.22 m), none from
  48 deg. The range starts at 52.3 deg with the grip of a climbable flight (1.08-1.20 x tan(slope),
  friction 1.40-1.92), so that it is the slope, not the grip, that is beyond.
- high step: the scripted controller mounts 0.28 m (5 of 6, 80 kg), none of 0.30 m or more; the camera
  controller (``docs/guard/carry-finetune-s0/policy-100k.pt``) mounts 0.30 m (9 of 18, 80 kg) and 0.40 m
  (1 of 6), none of 0.42 or 0.45 m, and mounted 5 of 100 held-out steps of 0.35-0.45 m (0.35-0.41 m)
  with 80 kg in a first run of the ``carry-beyond`` matrix. The range starts at 0.45 m and stops at the
  curbs' limit, with the random curbs' friction.
"""

from __future__ import annotations

import math

import numpy as np

from flipper_rl.sim.terrain.base import SPLITS, checker_cell, in_split
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.entries import TerrainEntry, random_entries
from flipper_rl.sim.terrain.sections import Flat, curb
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec
from flipper_rl.validation import check_choice

SLIPPERY_FRICTION_RATIO = (0.5, 0.95)
"""Friction / tan(slope) of the slippery flights (the ascent's rise, tread and steps): under 1 everywhere."""
STEEP_RISE_M = (0.22, 0.24)
"""Rise range of the steep flights (m)."""
STEEP_TREAD_M = (0.15, 0.17)
"""Tread range of the steep flights (m): with the rises, 52.3-58.0 deg."""
STEEP_FRICTION_RATIO = (1.08, 1.20)
"""Friction / tan(slope) of the steep flights: the ascent's lowest grip margins (friction 1.40-1.92)."""
HIGH_STEP_M = (0.45, 0.49)
"""Height range of the high steps (m)."""
HIGH_STEP_FRICTION = (0.55, 0.95)
"""Friction range of the high steps: the random curbs'."""

_SLIPPERY = {split: StairDistribution(friction_ratio=SLIPPERY_FRICTION_RATIO, split=split) for split in SPLITS}
_STEEP = {split: StairDistribution(rise_m=STEEP_RISE_M, tread_m=STEEP_TREAD_M, friction_ratio=STEEP_FRICTION_RATIO,
                                   split=split) for split in SPLITS}


def random_slippery_flight(rng: np.random.Generator, split: str = "all") -> StairSpec:
    """A flight up of the ascent's geometry whose friction is 0.5-0.95 x tan(slope).

    The split is the ascent's 4 x 4 x 4 checkerboard over (rise, tread, friction ratio).

    Raises:
        ValueError: ``split`` not in ``SPLITS``.
    """
    return _SLIPPERY[check_choice("split", split, SPLITS)].sample(rng)


def random_steep_flight(rng: np.random.Generator, split: str = "all") -> StairSpec:
    """A flight up of 52-58 deg (rise 0.22-0.24 m, tread 0.15-0.17 m, 3-10 steps), friction 1.08-1.20 x
    tan(slope); the split a checkerboard as the ascent's.

    Raises:
        ValueError: ``split`` not in ``SPLITS``.
    """
    return _STEEP[check_choice("split", split, SPLITS)].sample(rng)


def high_step(height_m: float, friction: float) -> CourseSpec:
    """One step up ``height_m`` high (a curb, laid as a random curb is), friction ``friction``.

    Raises:
        ValueError: ``height_m`` outside ``CURB_LIMITS_M`` or ``friction`` outside the limits (naming it).
    """
    return CourseSpec((Flat(0.6), curb(height_m), Flat(1.5)), friction=friction, kind="curb")


def random_high_step(rng: np.random.Generator, split: str = "all") -> CourseSpec:
    """One step up, 0.45-0.49 m, friction 0.55-0.95; the split a 4 x 4 checkerboard over (height, friction).

    Raises:
        ValueError: ``split`` not in ``SPLITS``.
    """
    check_choice("split", split, SPLITS)
    while True:  # rejection sampling: half the draws are kept on average
        height = float(rng.uniform(*HIGH_STEP_M))
        friction = float(rng.uniform(*HIGH_STEP_FRICTION))
        if in_split(split, checker_cell(height, HIGH_STEP_M), checker_cell(friction, HIGH_STEP_FRICTION)):
            return high_step(height, friction)


def _deg(rise_m: float, tread_m: float) -> str:
    return f"{math.degrees(math.atan2(rise_m, tread_m)):.0f}"


_ON_PURPOSE = "beyond the chair on purpose"
BEYOND_TERRAINS: dict[str, TerrainEntry] = {
    **random_entries("beyond-slippery-", "stairs-up", f"flights up too slippery to climb, {_ON_PURPOSE}: rise "
                     f"0.12-0.20 m, tread 0.25-0.35 m, 3-10 steps, friction {SLIPPERY_FRICTION_RATIO[0]:g}-"
                     f"{SLIPPERY_FRICTION_RATIO[1]:g} x tan(slope)", random_slippery_flight),
    **random_entries("beyond-steep-", "stairs-up", f"flights up too steep to climb, {_ON_PURPOSE}: "
                     f"{_deg(STEEP_RISE_M[0], STEEP_TREAD_M[1])}-{_deg(STEEP_RISE_M[1], STEEP_TREAD_M[0])} deg "
                     f"(rise {STEEP_RISE_M[0]:g}-{STEEP_RISE_M[1]:g} m, tread {STEEP_TREAD_M[0]:g}-"
                     f"{STEEP_TREAD_M[1]:g} m), friction {STEEP_FRICTION_RATIO[0]:g}-{STEEP_FRICTION_RATIO[1]:g} "
                     "x tan(slope)", random_steep_flight),
    **random_entries("beyond-high-step-", "curb", f"single steps up too high to mount, {_ON_PURPOSE}: "
                     f"{HIGH_STEP_M[0]:g}-{HIGH_STEP_M[1]:g} m, friction {HIGH_STEP_FRICTION[0]:g}-"
                     f"{HIGH_STEP_FRICTION[1]:g}", random_high_step),
}
"""The names of the ground beyond the chair in the catalogue."""
