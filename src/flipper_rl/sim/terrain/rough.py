"""Rough ground: a MuJoCo heightfield of seeded random bumps on one flat of a course.

:class:`RoughCourse` is a :class:`~flipper_rl.sim.terrain.course.CourseSpec` with one of its flats
(``rough_section``) covered by a heightfield (an ``<hfield>`` asset and a geom of type ``hfield``): at each
point the highest of many Gaussian bumps (mounds of random heights, about ``wavelength_m`` across, at random
places over the whole patch), so the ground under the left track is not the ground under the right one, and
the chassis rolls as well as pitches. The bumps are scaled so that the patch spans 0..``amplitude_m`` above
the flat, and eased to the flat's height over
``TAPER_M`` at its four edges (no step where it starts, ends or is driven off sideways). The field is a
pure function of the spec's fields: ``field_seed`` seeds its own generator, so the same seed gives the
same field, bit for bit, and the spec stays a frozen record of numbers (the env compares terrains).

Its kinds: ``rough`` (a 0.6 m run-in, a 3 m patch, a 1.5 m landing with the goal) and ``mixed-rough`` (a
random mixed course with a 2 m patch after one of its flats); ``mixed`` itself is left as it was.

Its terrain interface, where a profile would be ambiguous: :meth:`RoughCourse.floor_height` is the
heightfield's own surface under (x, y) (MuJoCo's two triangles a grid cell, as its ray casts and contacts
see it), so the privileged height above the floor is the chassis' own over the bumps; the patch is one
feature, level (``slope_rad`` 0, 0 steps), with ``rise_m`` the bumps' amplitude and ``tread_m`` their
wavelength, so that the privileged obstacle says how rough the ground ahead is and the scripted
controller crosses it as level ground; the goal stays on the last flat, off the patch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from flipper_rl.sim.terrain.base import SPLITS, Feature, checker_cell, in_split
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.entries import TerrainEntry, random_entries
from flipper_rl.sim.terrain.sections import Flat, Flight
from flipper_rl.validation import check_choice, check_number

AMPLITUDE_LIMITS_M = (0.01, 0.5)
"""Allowed bump amplitudes (m): the patch's highest point above its flat."""
WAVELENGTH_LIMITS_M = (0.25, 3.0)
"""Allowed bump wavelengths (m): at 0.25 m a bump is still 6 grid points across."""
GRID_STEP_M = 0.04
"""Largest spacing of the heightfield's grid (m), a sixth of the shortest wavelength's bump."""
TAPER_M = 0.3
"""Width of the band at each edge of the patch over which the bumps ease to the flat (m)."""
MIN_PATCH_M = 2 * TAPER_M + 0.2
"""Shortest flat a patch may cover (m): its two tapers and some rough ground between."""
HFIELD_BASE_M = 0.05
"""Depth of the heightfield's solid base below its flat (m): inside the flat's column or the floor."""
BUMPS_PER_WAVELENGTH_SQ = 1.5
"""Bumps per square wavelength of patch: about a quarter of it (10-43 % on 30 fields) stays within a tenth
of the amplitude of its flat."""
BUMP_PEAK = (0.5, 1.0)
"""Range of each bump's height, as a share of the highest."""
MAX_FIELD_SEED = 2**32 - 1
"""Largest ``field_seed`` (numpy's ``default_rng`` takes any, the JSON form keeps it exact)."""

ROUGH_AMPLITUDE_M = (0.05, 0.40)
"""Amplitude range of random rough patches (m)."""
ROUGH_WAVELENGTH_M = (0.3, 1.2)
"""Wavelength range of random rough patches (m)."""
ROUGH_FRICTION = (0.6, 1.0)
"""Friction range of random rough patches (every surface of the course)."""
ROUGH_PATCH_M = 3.0
"""Length of the patch of the ``rough`` kind (m)."""
MIXED_PATCH_M = 2.0
"""Length of the patch in a ``mixed-rough`` course (m): a mixed course is long already."""
PATCH_GAP_M = 0.6
"""Flat between a mixed course's patch and its next obstacle (m): the scripted controller's lead."""


def rough_field(length_m: float, width_m: float, amplitude_m: float, wavelength_m: float,
                field_seed: int) -> np.ndarray:
    """Heights (m) of a patch above its flat on its grid: shape (rows along y, columns along x).

    Row 0 is at y = -``width_m`` / 2 and column 0 at the patch's start, as in MuJoCo's ``hfield_data``;
    the grid spacing is at most :data:`GRID_STEP_M` along each axis. Every height is within
    0..``amplitude_m``, the highest is ``amplitude_m`` and the edges are 0.
    """
    rng = np.random.default_rng(field_seed)
    xs = np.linspace(0.0, length_m, max(math.ceil(length_m / GRID_STEP_M) + 1, 3))
    ys = np.linspace(-width_m / 2, width_m / 2, max(math.ceil(width_m / GRID_STEP_M) + 1, 3))
    sigma = wavelength_m / 4  # a bump is about a wavelength across at +-2 sigma
    # centres over the patch grown by a wavelength, so the edges see as many bumps as the middle
    lo_x, hi_x = -wavelength_m, length_m + wavelength_m
    lo_y, hi_y = -width_m / 2 - wavelength_m, width_m / 2 + wavelength_m
    n = math.ceil(BUMPS_PER_WAVELENGTH_SQ * (hi_x - lo_x) * (hi_y - lo_y) / wavelength_m**2)
    cx, cy = rng.uniform(lo_x, hi_x, n), rng.uniform(lo_y, hi_y, n)
    peak = rng.uniform(*BUMP_PEAK, n)
    gx = np.exp(-((xs[None, :] - cx[:, None]) ** 2) / (2 * sigma**2))  # a Gaussian is separable
    gy = np.exp(-((ys[None, :] - cy[:, None]) ** 2) / (2 * sigma**2))
    # The highest bump at each point, not their sum: a sum of many overlapping bumps is a smooth plateau
    # whose few extremes set its scale (under a track it swung by a seventh of the amplitude); the highest
    # of them keeps each one's shape, so the ground goes from the flat to near the amplitude and back
    # about once a wavelength, independently under each track.
    field = np.zeros((ys.size, xs.size))
    for k in range(n):
        np.maximum(field, peak[k] * np.outer(gy[k], gx[k]), out=field)
    field *= _taper(ys + width_m / 2, width_m)[:, None] * _taper(xs, length_m)[None, :]
    top = float(field.max())
    # scaled after the taper, so that the highest point is the amplitude wherever it lies
    return amplitude_m * field / top if top > 0 else field


def _taper(s: np.ndarray, length_m: float) -> np.ndarray:
    """0 at both ends of 0..``length_m``, 1 from :data:`TAPER_M` in, a smoothstep between."""
    u = np.clip(np.minimum(s, length_m - s) / TAPER_M, 0.0, 1.0)
    return u * u * (3 - 2 * u)


@dataclass(frozen=True)
class RoughCourse(CourseSpec):
    """A :class:`CourseSpec` with a heightfield of random bumps on one flat (the course's fields as there).

    Attributes:
        rough_section: Index of the :class:`Flat` the patch covers, whole: neither the first (the robot
            starts on it) nor the last (the goal's).
        amplitude_m: Height of the patch's highest point above the flat (m), within ``AMPLITUDE_LIMITS_M``.
        wavelength_m: Size of the bumps (m), within ``WAVELENGTH_LIMITS_M``.
        field_seed: Seed of the bumps (0..``MAX_FIELD_SEED``): the same seed, the same field.
        kind: A label for tables (``"rough"`` by default).
    """

    sections: tuple = (Flat(0.6), Flat(ROUGH_PATCH_M), Flat(1.5))
    width_m: float = 2.0
    friction: float = 0.8
    kind: str = "rough"
    rough_section: int = 1
    amplitude_m: float = 0.15
    wavelength_m: float = 0.6
    field_seed: int = 0

    def __post_init__(self) -> None:
        """The course's checks, then the patch's.

        Raises:
            ValueError: Naming the field: ``rough_section`` not the index of an inner :class:`Flat` of at
                least ``MIN_PATCH_M``, ``amplitude_m`` / ``wavelength_m`` / ``field_seed`` out of range.
        """
        super().__post_init__()
        n = len(self.sections)
        index = check_number("rough_section", self.rough_section, ge=1, le=n - 2, integer=True)
        patch = self.sections[index]
        if not isinstance(patch, Flat) or patch.length_m < MIN_PATCH_M:
            raise ValueError(f"rough_section={index} is a {type(patch).__name__}"
                             f"{f' of {patch.length_m} m' if isinstance(patch, Flat) else ''}; allowed: "
                             f"the index of a Flat of at least {MIN_PATCH_M:g} m between the first and the last")
        object.__setattr__(self, "rough_section", index)
        for name, (lo, hi) in (("amplitude_m", AMPLITUDE_LIMITS_M), ("wavelength_m", WAVELENGTH_LIMITS_M)):
            object.__setattr__(self, name, check_number(name, getattr(self, name), ge=lo, le=hi))
        object.__setattr__(self, "field_seed", check_number("field_seed", self.field_seed, ge=0,
                                                            le=MAX_FIELD_SEED, integer=True))

    # --- the patch ---------------------------------------------------------------------
    @cached_property
    def _patch(self) -> tuple[float, float, float, np.ndarray]:
        """(course x of its start, course x of its end, height of its flat, heights above the flat)."""
        pieces, _ = self._shape
        # each Flat and Ramp is one piece of the profile, a Flight one per step
        i = sum(s.num_steps if isinstance(s, Flight) else 1 for s in self.sections[:self.rough_section])
        p = pieces[i]
        return p.x0, p.x1, p.z0, rough_field(p.x1 - p.x0, self.width_m, self.amplitude_m, self.wavelength_m,
                                             self.field_seed)

    @property
    def heights(self) -> np.ndarray:
        """The patch's heights above its flat (m), rows along y from -``width_m`` / 2, columns along x."""
        return self._patch[3]

    def patch_height(self, x_m: float, y_m: float) -> float:
        """Height of the patch above its flat under course position (``x_m``, ``y_m``) (m), 0 off it.

        Interpolated as MuJoCo triangulates a heightfield: each grid cell is two triangles split along the
        diagonal from its (-x, -y) corner to its (+x, +y) corner.
        """
        x0, x1, _, h = self._patch
        half = self.width_m / 2
        if not (x0 <= x_m <= x1 and -half <= y_m <= half):
            return 0.0
        rows, cols = h.shape
        u, v = (x_m - x0) / (x1 - x0) * (cols - 1), (y_m + half) / self.width_m * (rows - 1)
        c, r = min(int(u), cols - 2), min(int(v), rows - 2)
        s, t = u - c, v - r
        h00, h10, h01, h11 = h[r, c], h[r, c + 1], h[r + 1, c], h[r + 1, c + 1]
        if s >= t:
            return float(h00 + s * (h10 - h00) + t * (h11 - h10))
        return float(h00 + t * (h01 - h00) + s * (h11 - h01))

    # --- the terrain interface -----------------------------------------------------------
    def floor_height(self, x_m: float, y_m: float = 0.0) -> float:
        """Height of the surface under (``x_m``, ``y_m``) (m): the profile's, plus the patch where it is."""
        return super().floor_height(x_m) + self.patch_height(x_m, y_m)

    def features(self) -> tuple[Feature, ...]:
        """The course's obstacles and the patch, in driving order: a level feature (0 steps) whose rise is
        the bumps' amplitude and whose tread is their wavelength."""
        x0, x1, _, _ = self._patch
        patch = Feature(up=True, x_start=x0, x_end=x1, slope_rad=0.0, rise_m=self.amplitude_m,
                        tread_m=self.wavelength_m, num_steps=0)
        return tuple(sorted((*super().features(), patch), key=lambda f: f.x_start))

    def to_dict(self) -> dict:
        return {**super().to_dict(), "rough_section": self.rough_section, "amplitude_m": self.amplitude_m,
                "wavelength_m": self.wavelength_m, "field_seed": self.field_seed}

    # --- MJCF ------------------------------------------------------------------------------
    def mjcf_assets(self) -> str:
        """Asset MJCF: the patch's ``<hfield>`` (:func:`flipper_rl.sim.scene.scene_xml` adds it)."""
        x0, x1, _, h = self._patch
        top = float(h.max()) or 1e-6  # a size's z must be positive, even for a field of zeros
        # MuJoCo rescales elevations to 0..1 (min to max); written so, with the top as the size's z, it keeps
        # them; its XML rows run from +y down (an image's), its hfield_data rows from -y: flipped here.
        elevation = " ".join(f"{v:.6f}" for v in (h[::-1] / top).ravel())
        rows, cols = h.shape
        return (f'<hfield name="rough_patch" nrow="{rows}" ncol="{cols}" size="{(x1 - x0) / 2:.6f} '
                f'{self.width_m / 2:.6f} {top:.6f} {HFIELD_BASE_M}" elevation="{elevation}"/>')

    def mjcf(self) -> str:
        """The course's MJCF and the heightfield's geom on its flat (in the depth rays' group 0)."""
        x0, x1, z0, _ = self._patch
        fr = f"{self.friction:.4f} 0.005 0.0001"
        geom = (f'<geom name="rough" type="hfield" hfield="rough_patch" pos="{(x0 + x1) / 2:.6f} 0 {z0:.6f}" '
                f'friction="{fr}" material="stair_a" class="terrain"/>')
        return f"{super().mjcf()}\n    {geom}"


def _rough_draw(rng: np.random.Generator, split: str) -> tuple[float, float, float, int]:
    """(amplitude, wavelength, friction, field seed) from a 4 x 4 x 4 checkerboard's ``split``."""
    check_choice("split", split, SPLITS)
    while True:  # rejection sampling: half the draws are kept on average
        amplitude = float(rng.uniform(*ROUGH_AMPLITUDE_M))
        wavelength = float(rng.uniform(*ROUGH_WAVELENGTH_M))
        friction = float(rng.uniform(*ROUGH_FRICTION))
        if in_split(split, checker_cell(amplitude, ROUGH_AMPLITUDE_M), checker_cell(wavelength, ROUGH_WAVELENGTH_M),
                    checker_cell(friction, ROUGH_FRICTION)):
            return amplitude, wavelength, friction, int(rng.integers(MAX_FIELD_SEED + 1))


def random_rough(rng: np.random.Generator, split: str = "all") -> RoughCourse:
    """A 3 m rough patch (bumps 0.05-0.40 m high, 0.3-1.2 m across, friction 0.6-1.0) between flats.

    The split is a 4 x 4 x 4 checkerboard over (amplitude, wavelength, friction); the field's seed is
    drawn apart from the split, after the kept draw (a field of its own each time).
    """
    amplitude, wavelength, friction, seed = _rough_draw(rng, split)
    return RoughCourse(friction=friction, amplitude_m=amplitude, wavelength_m=wavelength, field_seed=seed)


def with_rough_patch(course: CourseSpec, rng: np.random.Generator, split: str = "all",
                     kind: str = "mixed-rough") -> RoughCourse:
    """``course`` with a ``MIXED_PATCH_M`` rough patch (drawn as :func:`random_rough` draws one) after one
    of its flats but the last, then ``PATCH_GAP_M`` of flat before the obstacle that followed that flat.

    The course keeps its friction when it is higher than the patch's (its obstacles were drawn for it)."""
    amplitude, wavelength, friction, seed = _rough_draw(rng, split)
    flats = [i for i, s in enumerate(course.sections[:-1]) if isinstance(s, Flat)]
    after = flats[int(rng.integers(len(flats)))]
    sections = (*course.sections[:after + 1], Flat(MIXED_PATCH_M), Flat(PATCH_GAP_M), *course.sections[after + 1:])
    return RoughCourse(sections, goal_distance_m=course.goal_distance_m, width_m=course.width_m,
                       friction=max(course.friction, friction), kind=kind, rough_section=after + 1,
                       amplitude_m=amplitude, wavelength_m=wavelength, field_seed=seed)


_RANGES = (f"bumps {ROUGH_AMPLITUDE_M[0]:g}-{ROUGH_AMPLITUDE_M[1]:g} m high and {ROUGH_WAVELENGTH_M[0]:g}-"
           f"{ROUGH_WAVELENGTH_M[1]:g} m across, friction {ROUGH_FRICTION[0]:g}-{ROUGH_FRICTION[1]:g}")
ROUGH_TERRAINS: dict[str, TerrainEntry] = {
    "rough": TerrainEntry("rough", "a 3 m rough patch, bumps 0.15 m high and 0.6 m across, friction 0.8",
                          spec=RoughCourse()),
    **random_entries("rough-", "rough", f"{ROUGH_PATCH_M:g} m rough patches, {_RANGES}", random_rough),
}
"""The rough patches' names in the catalogue (the mixed courses with one: :mod:`~.catalogue`)."""
