"""Stair terrain: a parametric flight of stairs, its presets and its random distribution.

A flight is described by :class:`StairSpec` and turned into MJCF geoms by
:func:`stairs_mjcf`. Course coordinates: the robot starts at x = 0 facing +x;
the first riser stands ``approach_m`` ahead of the front of its tracks; the
flight is centred on y = 0; z = 0 is the floor. A :class:`StairSpec` is a
:class:`~flipper_rl.sim.terrain.base.TerrainSpec`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from flipper_rl.sim.robot import TRACK_HALF_LENGTH_M
from flipper_rl.sim.terrain.base import LIMITS, MAX_SLOPE_DEG, NOSING_RADIUS_M, SPLITS, Feature, checker_cell
from flipper_rl.validation import bounds, check_choice, check_number, validate_fields


@dataclass(frozen=True)
class StairSpec:
    """Geometry and surface of one flight of stairs.

    Attributes:
        num_steps: Number of risers.
        rise_m: Height of each step (m).
        tread_m: Depth of each step (m).
        width_m: Width of the flight (m).
        approach_m: Flat floor between the front of the tracks at the start and the first riser (m).
        landing_m: Depth of the flat top landing (m).
        goal_distance_m: Goal line on the landing, measured from the top edge (m). The goal is
            reached when the chassis centre crosses it.
        friction: Sliding friction coefficient of every terrain surface.
    """

    num_steps: int = 6
    rise_m: float = 0.17
    tread_m: float = 0.29
    width_m: float = 1.6
    approach_m: float = 0.6
    landing_m: float = 1.5
    goal_distance_m: float = 0.6
    friction: float = 0.65

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad field and its allowed range.

        Valid fields are stored as plain ``int`` (``num_steps``) and ``float``: a ``6.0`` or a
        numpy scalar would otherwise reach code that needs the plain type (``range(num_steps)``).
        """
        for name, (lo, hi) in LIMITS.items():
            value = check_number(name, getattr(self, name), ge=lo, le=hi, integer=name == "num_steps")
            object.__setattr__(self, name, value)  # frozen dataclass
        if self.slope_deg > MAX_SLOPE_DEG:
            raise ValueError(
                f"rise_m={self.rise_m} with tread_m={self.tread_m} gives a {self.slope_deg:.1f} deg "
                f"flight; allowed slope is at most {MAX_SLOPE_DEG} deg (rise/tread <= "
                f"{math.tan(math.radians(MAX_SLOPE_DEG)):.3f})"
            )
        if self.goal_distance_m > self.landing_m - 0.2:
            raise ValueError(
                f"goal_distance_m={self.goal_distance_m} must be at most landing_m - 0.2 = "
                f"{self.landing_m - 0.2:.2f} so the goal lies on the landing"
            )

    # --- derived geometry (course coordinates, metres) ---------------------------------
    @property
    def slope_deg(self) -> float:
        return math.degrees(math.atan2(self.rise_m, self.tread_m))

    @property
    def first_riser_x(self) -> float:
        return TRACK_HALF_LENGTH_M + self.approach_m

    @property
    def top_edge_x(self) -> float:
        return self.first_riser_x + self.num_steps * self.tread_m

    @property
    def height_m(self) -> float:
        return self.num_steps * self.rise_m

    @property
    def goal_x(self) -> float:
        return self.top_edge_x + self.goal_distance_m

    def floor_height(self, x_m: float, y_m: float = 0.0) -> float:
        """Height of the terrain surface under course position ``x_m`` (the same at every ``y_m``)."""
        if x_m < self.first_riser_x:
            return 0.0
        step = min(int((x_m - self.first_riser_x) // self.tread_m) + 1, self.num_steps)
        return step * self.rise_m

    def to_dict(self) -> dict:
        return asdict(self)

    # --- the rest of flipper_rl.sim.terrain.base.TerrainSpec -----------------------------------
    kind = "stairs-up"
    start_height_m = 0.0
    start_y_m = 0.0
    start_yaw_rad = 0.0
    start_roll_rad = 0.0

    @property
    def goal_height_m(self) -> float:
        return self.height_m

    def features(self) -> tuple[Feature, ...]:
        """The flight as the one obstacle of this terrain."""
        return (Feature(up=True, x_start=self.first_riser_x, x_end=self.top_edge_x,
                        slope_rad=math.atan2(self.rise_m, self.tread_m), rise_m=self.rise_m, tread_m=self.tread_m,
                        num_steps=self.num_steps),)

    def mjcf(self) -> str:
        """Worldbody MJCF of this flight (:func:`stairs_mjcf`)."""
        return stairs_mjcf(self)


def _range_bounds(name: str) -> dict:
    """Field metadata of a StairDistribution range: a (low, high) pair within ``LIMITS[name]``."""
    lo, hi = LIMITS[name]
    return bounds(ge=lo, le=hi, min_len=2, max_len=2)


PRESETS: dict[str, StairSpec] = {
    "standard": StairSpec(),
}
"""Named fixed flights. ``standard``: 6 x 0.17 m rise, 0.29 m tread (the paper's scene in spirit)."""


@dataclass(frozen=True)
class StairDistribution:
    """Uniform ranges of the randomized training distribution (inclusive bounds).

    Attributes:
        rise_m: Range of step rise (m).
        tread_m: Range of step tread (m).
        num_steps: Range of the number of steps.
        friction_ratio: Range of friction / tan(slope). A track slides back down a flight
            whose friction is under tan(slope) whatever its flippers do, and climbs almost
            anything far above it; drawing the ratio keeps every flight in the band where
            flipper control decides success (``standard``: 0.65 / tan(30.4 deg) = 1.11).
    """

    rise_m: tuple[float, float] = field(default=(0.12, 0.20), metadata=_range_bounds("rise_m"))
    tread_m: tuple[float, float] = field(default=(0.25, 0.35), metadata=_range_bounds("tread_m"))
    num_steps: tuple[int, int] = field(default=(3, 10), metadata=_range_bounds("num_steps"))
    # Any positive ratio; the friction it gives is checked against LIMITS in __post_init__.
    friction_ratio: tuple[float, float] = field(default=(1.08, 1.30), metadata=bounds(gt=0, min_len=2, max_len=2))
    split: str = "all"
    """``"all"``, or ``"train"`` / ``"heldout"``: the two halves of a 4 x 4 x 4 checkerboard over
    (rise, tread, friction ratio) (see :meth:`cell_parity`). Learned controllers train on
    ``"train"`` and are scored on ``"heldout"``: every held-out flight has a geometry and
    friction combination from a cell the training never drew from. ``standard`` lies in a
    training cell."""

    def __post_init__(self) -> None:
        """Check that every flight :meth:`sample` can draw is a valid :class:`StairSpec`.

        Raises:
            ValueError: Naming the bad field (or pair of fields), its value and what is allowed.
        """
        validate_fields(self)
        check_choice("split", self.split, SPLITS)
        # The checkerboard splits each of these ranges into 4 cells: it needs a non-empty range.
        for name in ("rise_m", "tread_m", "friction_ratio"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name}={getattr(self, name)!r}; allowed: (low, high) with low < high")
        if self.num_steps[0] > self.num_steps[1]:
            raise ValueError(f"num_steps={self.num_steps!r}; allowed: (low, high) with low <= high")
        # The extremes of the drawn flights are at the corners of the ranges; each expression is
        # the one sample() and StairSpec compute, so rounding cannot put a draw past a corner.
        (rise_lo, rise_hi), (tread_lo, tread_hi) = self.rise_m, self.tread_m
        steepest_deg = math.degrees(math.atan2(rise_hi, tread_lo))
        if steepest_deg > MAX_SLOPE_DEG:
            raise ValueError(
                f"rise_m={self.rise_m!r} with tread_m={self.tread_m!r} can draw a {steepest_deg:.1f} deg flight; "
                f"allowed: at most {MAX_SLOPE_DEG} deg (rise_m[1] / tread_m[0] <= "
                f"{math.tan(math.radians(MAX_SLOPE_DEG)):.3f})"
            )
        lo, hi = LIMITS["friction"]
        least = self.friction_ratio[0] * rise_lo / tread_hi
        most = self.friction_ratio[1] * rise_hi / tread_lo
        if least < lo or most > hi:
            raise ValueError(
                f"friction_ratio={self.friction_ratio!r} with rise_m={self.rise_m!r} and tread_m={self.tread_m!r} "
                f"draws friction {least:.3g} to {most:.3g}; allowed: friction within [{lo}, {hi}]"
            )

    def cell_parity(self, rise_m: float, tread_m: float, friction_ratio: float) -> int:
        """0 for held-out cells, 1 for training cells of the 4 x 4 x 4 checkerboard."""
        return (checker_cell(rise_m, self.rise_m) + checker_cell(tread_m, self.tread_m)
                + checker_cell(friction_ratio, self.friction_ratio)) % 2

    def sample(self, rng: np.random.Generator, base: StairSpec | None = None) -> StairSpec:
        """Draw one flight; every draw comes from ``rng``. Other fields come from ``base``."""
        base = base or StairSpec()
        while True:  # rejection sampling for the split: half the draws are kept on average
            rise = float(rng.uniform(*self.rise_m))
            tread = float(rng.uniform(*self.tread_m))
            ratio = float(rng.uniform(*self.friction_ratio))
            num_steps = int(rng.integers(self.num_steps[0], self.num_steps[1] + 1))
            parity = self.cell_parity(rise, tread, ratio)
            if self.split == "all" or parity == (1 if self.split == "train" else 0):
                break
        return replace(base, rise_m=rise, tread_m=tread, num_steps=num_steps, friction=ratio * rise / tread)


def stairs_mjcf(spec: StairSpec) -> str:
    """Worldbody MJCF of the floor, the steps and the landing for ``spec``.

    Each step is one solid box from the floor up, so the flight has no gaps
    for a flipper to fall into and a ray hits a riser or a tread, never the inside.
    """
    fr = f"{spec.friction:.4f} 0.005 0.0001"
    half_w = spec.width_m / 2
    lines = [
        f'<geom name="floor" type="plane" size="0 0 0.05" material="floor" friction="{fr}" '
        'class="terrain"/>'
    ]
    # Each step is a solid column from the floor up, so no ray or flipper
    # ever meets the inside of the flight. The edge is rounded (radius
    # NOSING_RADIUS_M): against a sharp box edge the contact normal can tilt off
    # the belt's face and turn part of the belt's surface velocity into a push
    # along the normal, which made the robot hop down the flight.
    r = NOSING_RADIUS_M
    for i in range(1, spec.num_steps + 1):
        x0 = spec.first_riser_x + (i - 1) * spec.tread_m
        h = i * spec.rise_m
        mat = "stair_a" if i % 2 else "stair_b"
        common = f'friction="{fr}" material="{mat}" class="terrain"'
        body_len = spec.tread_m - r
        lines.append(
            f'<geom name="step_{i}" type="box" pos="{x0 + r + body_len / 2:.5f} 0 {h / 2:.5f}" '
            f'size="{body_len / 2:.5f} {half_w:.5f} {h / 2:.5f}" {common}/>'
        )
        # The rounding is in geom group 2, which the depth cameras' rays skip:
        # it changes a depth by at most 1 cm (under the 17.6 mm storage step) and
        # halves the geoms each ray must test.
        lines.append(
            f'<geom name="riser_{i}" type="box" pos="{x0 + r / 2:.5f} 0 {(h - r) / 2:.5f}" '
            f'size="{r / 2:.5f} {half_w:.5f} {(h - r) / 2:.5f}" group="2" {common}/>'
        )
        lines.append(
            f'<geom name="nosing_{i}" type="cylinder" size="{r}" fromto="{x0 + r:.5f} '
            f'{-half_w:.5f} {h - r:.5f} {x0 + r:.5f} {half_w:.5f} {h - r:.5f}" group="2" {common}/>'
        )
    h = spec.height_m
    lines.append(
        f'<geom name="landing" type="box" pos="{spec.top_edge_x + spec.landing_m / 2:.5f} 0 '
        f'{h / 2:.5f}" size="{spec.landing_m / 2:.5f} {half_w:.5f} {h / 2:.5f}" '
        f'friction="{fr}" material="stair_a" class="terrain"/>'
    )
    lines.append(
        f'<site name="goal" pos="{spec.goal_x:.5f} 0 {h + 0.005:.5f}" type="box" '
        f'size="0.02 {half_w:.5f} 0.005" rgba="0.1 0.9 0.2 0.8"/>'
    )
    return "\n    ".join(lines)
