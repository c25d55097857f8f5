"""Every named terrain: fixed presets and seeded random distributions with a train / held-out split.

Kinds: ``stairs-up`` (:mod:`flipper_rl.sim.terrain.stairs`, the paper's task), ``stairs-down``, ``curb``,
``ramp`` and ``mixed`` courses (:mod:`flipper_rl.sim.terrain.course`), and ``multi`` (each episode one of the
other kinds' random terrains, for training one controller on all of them); ground that differs left and
right: ``stairs-yaw`` (a flight met at an angle, :mod:`flipper_rl.sim.terrain.angled`), ``side-step`` (a
step under one track, :mod:`flipper_rl.sim.terrain.one_side`) and ``side-slope``
(:mod:`flipper_rl.sim.terrain.side_slope`), ``rough`` patches of a heightfield and ``mixed-rough`` courses
with one (:mod:`flipper_rl.sim.terrain.rough`); and ground beyond the chair on purpose, flights too slippery or
too steep and steps too high (:mod:`flipper_rl.sim.terrain.beyond`). ``flipper-rl terrains`` lists them.

Splits: each random kind draws its parameters from a checkerboard of cells over its ranges (as
:class:`~flipper_rl.sim.terrain.stairs.StairDistribution` does for the ascent); ``train`` keeps one colour
and ``heldout`` the other, so every held-out terrain has a combination of parameters that training
never drew from. A mixed course is held-out when every obstacle in it is.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from flipper_rl.sim.terrain.angled import ANGLED_TERRAINS, random_angled_stairs
from flipper_rl.sim.terrain.base import LIMITS, checker_cell, in_split
from flipper_rl.sim.terrain.beyond import BEYOND_TERRAINS
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.entries import TerrainEntry, random_entries
from flipper_rl.sim.terrain.one_side import ONE_SIDE_TERRAINS, random_side_step
from flipper_rl.sim.terrain.rough import ROUGH_TERRAINS, RoughCourse, with_rough_patch
from flipper_rl.sim.terrain.sections import Flat, Flight, Ramp, curb
from flipper_rl.sim.terrain.side_slope import SIDE_SLOPE_TERRAINS, random_side_slope
from flipper_rl.sim.terrain.stairs import PRESETS, StairDistribution, StairSpec

CURB_HEIGHT_M = (0.05, 0.25)
"""Height range of random curbs (m); on the passenger chair the scripted controller mounts 0.28 m, none
from 0.30 m (docs/carry-beyond.md)."""
CURB_FRICTION = (0.55, 0.95)
"""Friction range of random curbs: from where a 0.25 m curb needs the flippers to where a track climbs it."""
RAMP_SLOPE_DEG = (5.0, 30.0)
"""Slope range of random ramps."""
RAMP_LENGTH_M = (1.0, 2.5)
"""Length range (along x) of random ramps."""
RAMP_FRICTION_RATIO = (1.15, 1.6)
"""Friction / tan(slope) of random ramps: under 1 no track climbs the ramp whatever its flippers do;
the range keeps the climb possible on the tracks, so the flippers matter only at the ramp's ends."""
MIXED_OBSTACLES = (2, 4)
"""Obstacles in a random mixed course."""
MIXED_STEPS = (3, 6)
"""Steps of a flight in a random mixed course (shorter than a lone flight: the course is long)."""
MIXED_LANDING_M = (1.0, 2.0)
"""Flat between the obstacles of a random mixed course."""


def _stair_flight(rng: np.random.Generator, split: str, steps: tuple[int, int] | None = None) -> StairSpec:
    dist = StairDistribution(split=split) if steps is None else StairDistribution(split=split, num_steps=steps)
    return dist.sample(rng)


def _descent(s: StairSpec) -> CourseSpec:
    return CourseSpec((Flat(s.approach_m), Flight(s.num_steps, s.rise_m, s.tread_m, down=True), Flat(s.landing_m)),
                      goal_distance_m=s.goal_distance_m, width_m=s.width_m, friction=s.friction, kind="stairs-down")


def _curb_draw(rng: np.random.Generator, split: str) -> tuple[float, bool, float]:
    while True:
        height = float(rng.uniform(*CURB_HEIGHT_M))
        friction = float(rng.uniform(*CURB_FRICTION))
        down = bool(rng.random() < 0.5)
        if in_split(split, checker_cell(height, CURB_HEIGHT_M), checker_cell(friction, CURB_FRICTION)):
            return height, down, friction


def _ramp_draw(rng: np.random.Generator, split: str) -> tuple[Ramp, float]:
    while True:
        slope = float(rng.uniform(*RAMP_SLOPE_DEG))
        ratio = float(rng.uniform(*RAMP_FRICTION_RATIO))
        ramp = Ramp(slope, float(rng.uniform(*RAMP_LENGTH_M)), down=bool(rng.random() < 0.5))
        if in_split(split, checker_cell(slope, RAMP_SLOPE_DEG), checker_cell(ratio, RAMP_FRICTION_RATIO)):
            friction = float(np.clip(ratio * math.tan(math.radians(slope)), *LIMITS["friction"]))
            return ramp, friction


def random_stairs_down(rng: np.random.Generator, split: str = "all") -> CourseSpec:
    """A flight from the ascent's distribution, descended from its top landing."""
    return _descent(_stair_flight(rng, split))


def random_curb(rng: np.random.Generator, split: str = "all") -> CourseSpec:
    """One curb, up or down, 0.05-0.25 m."""
    height, down, friction = _curb_draw(rng, split)
    return CourseSpec((Flat(0.6), curb(height, down), Flat(1.5)), friction=friction, kind="curb")


def random_ramp(rng: np.random.Generator, split: str = "all") -> CourseSpec:
    """One ramp, up or down, 5-30 deg."""
    ramp, friction = _ramp_draw(rng, split)
    return CourseSpec((Flat(0.6), ramp, Flat(1.5)), friction=friction, kind="ramp")


def random_mixed(rng: np.random.Generator, split: str = "all") -> CourseSpec:
    """2-4 obstacles (flights up and down, curbs, ramps) with landings between; one friction.

    Each obstacle draws a friction as its kind does (a flight: a ratio to its slope); the course
    takes the highest, which the obstacle that needs the most grip was drawn for (with the lowest
    a 25 deg flight would follow a 7 deg ramp's 0.18, which no track climbs). Every obstacle is
    drawn from its kind's split.
    """
    sections: list = [Flat(0.6)]
    friction = None
    for i in range(int(rng.integers(MIXED_OBSTACLES[0], MIXED_OBSTACLES[1] + 1))):
        if i:
            sections.append(Flat(float(rng.uniform(*MIXED_LANDING_M))))
        kind = _OBSTACLE_KINDS[int(rng.integers(len(_OBSTACLE_KINDS)))]
        if kind.startswith("stairs"):
            s = _stair_flight(rng, split, MIXED_STEPS)
            sections.append(Flight(s.num_steps, s.rise_m, s.tread_m, down=kind == "stairs-down"))
            f = s.friction
        elif kind == "curb":
            height, down, f = _curb_draw(rng, split)
            sections.append(curb(height, down))
        else:
            ramp, f = _ramp_draw(rng, split)
            sections.append(ramp)
        friction = f if friction is None else max(friction, f)
    sections.append(Flat(1.5))
    return CourseSpec(tuple(sections), friction=friction, kind="mixed")


_RANDOM_KINDS: dict[str, Callable[[np.random.Generator, str], StairSpec | CourseSpec]] = {
    "stairs-up": _stair_flight, "stairs-down": random_stairs_down, "curb": random_curb,
    "ramp": random_ramp, "mixed": random_mixed,
}
"""Each terrain kind and its random draw ``draw(rng, split)``: the one list of the kinds."""
KINDS = tuple(_RANDOM_KINDS)
"""Terrain kinds (``multi`` mixes them per episode)."""
ASYMMETRIC_KINDS = ("stairs-yaw", "side-step", "side-slope", "rough", "mixed-rough")
"""Kinds whose ground differs left and right (:mod:`~flipper_rl.sim.terrain.angled`,
:mod:`~flipper_rl.sim.terrain.one_side`, :mod:`~flipper_rl.sim.terrain.side_slope`,
:mod:`~flipper_rl.sim.terrain.rough`); ``multi`` and ``mixed`` leave them out, so that what they draw
(and every figure on them) is what it was before these kinds existed: a mixed course with a rough patch
is a kind of its own, ``mixed-rough``."""
ALL_KINDS = KINDS + ASYMMETRIC_KINDS
"""Every terrain kind a named terrain may have."""
_OBSTACLE_KINDS = tuple(kind for kind in KINDS if kind != "mixed")
"""The kinds a random mixed course strings together (every kind but itself)."""


def _one_of(kinds: tuple[str, ...], rng: np.random.Generator, split: str, draws: dict | None = None):
    """One of ``kinds`` (uniformly), drawn from its own distribution (in ``draws``, by default the symmetric
    kinds') and split."""
    kind = kinds[int(rng.integers(len(kinds)))]
    return (_RANDOM_KINDS if draws is None else draws)[kind](rng, split)


def random_multi(rng: np.random.Generator, split: str = "all") -> StairSpec | CourseSpec:
    """One of the kinds (uniformly), drawn from its own distribution and split."""
    return _one_of(KINDS, rng, split)


FLIGHT_KINDS = ("stairs-up", "stairs-down")
"""The kinds ``flights`` mixes."""


def random_flights(rng: np.random.Generator, split: str = "all") -> StairSpec | CourseSpec:
    """A flight up or down (even odds), from the ascent's ranges and ``split``: the passenger's ride
    is measured on both (docs/comfort.md), so its controllers train on both."""
    return _one_of(FLIGHT_KINDS, rng, split)


CARRY_KINDS = ("stairs-up", "stairs-down", "mixed")
"""The kinds ``carry`` mixes: what a chair carrying a person meets (flights up and down, mixed courses)."""
SIDED_KINDS = {"stairs-yaw": random_angled_stairs, "side-step": random_side_step, "side-slope": random_side_slope}
"""The kinds ``asymmetric`` mixes and their draws: the ground that differs left and right under whole tracks
(rough ground, a kind apart, changes the contact everywhere)."""
MIXTURES: dict[str, tuple[Callable[[np.random.Generator, str], StairSpec | CourseSpec], tuple[str, ...]]] = {
    "multi": (random_multi, KINDS), "flights": (random_flights, FLIGHT_KINDS),
    "carry": (functools.partial(_one_of, CARRY_KINDS), CARRY_KINDS),
    "asymmetric": (functools.partial(_one_of, tuple(SIDED_KINDS), draws=SIDED_KINDS), tuple(SIDED_KINDS)),
}
"""The draws that mix kinds per episode, and the kinds each gives: every kind, flights up and down,
flights and mixed courses, or the sided kinds."""


MIXED_PRESET = CourseSpec(
    (Flat(0.6), Flight(4, 0.17, 0.29), Flat(1.2), Flight(4, 0.17, 0.29, down=True), Flat(1.0),
     curb(0.12, down=True), Flat(1.0), Ramp(15.0, 1.5), Flat(1.5)),
    friction=0.65, kind="mixed")
MIXED_ROUGH_PRESET = RoughCourse(
    (*MIXED_PRESET.sections[:3], Flat(2.0), Flat(0.6), *MIXED_PRESET.sections[3:]), width_m=MIXED_PRESET.width_m,
    friction=0.8, kind="mixed-rough", rough_section=3, amplitude_m=0.15, wavelength_m=0.6)
"""The mixed preset with a 2 m rough patch on the landing between its flights (the ``rough`` preset's bumps)."""


def random_mixed_rough(rng: np.random.Generator, split: str = "all") -> RoughCourse:
    """A random mixed course (:func:`random_mixed`, the same draws) with a rough patch after one of its flats
    (:func:`~flipper_rl.sim.terrain.rough.with_rough_patch`), both from ``split``."""
    return with_rough_patch(random_mixed(rng, split), rng, split)


def _randoms(prefix: str, kind: str, what: str) -> dict[str, TerrainEntry]:
    """The random terrains of ``kind`` (one of ``KINDS`` or a mixture), one per split."""
    return random_entries(prefix, kind, what, MIXTURES[kind][0] if kind in MIXTURES else _RANDOM_KINDS[kind])


TERRAINS: dict[str, TerrainEntry] = {
    "standard": TerrainEntry("stairs-up", "6 x 0.17 m rise, 0.29 m tread, friction 0.65: the paper's scene",
                             spec=PRESETS["standard"]),
    **_randoms("", "stairs-up", "flights up: rise 0.12-0.20 m, tread 0.25-0.35 m, 3-10 steps"),
    "stairs-down": TerrainEntry("stairs-down", "the standard flight, descended from its top landing",
                                spec=_descent(PRESETS["standard"])),
    **_randoms("stairs-down-", "stairs-down", "flights down (the ascent's ranges)"),
    "curb-up": TerrainEntry("curb", "one 0.15 m curb up, friction 0.65",
                            spec=CourseSpec((Flat(0.6), curb(0.15), Flat(1.5)), kind="curb")),
    "curb-down": TerrainEntry("curb", "one 0.15 m curb down, friction 0.65",
                              spec=CourseSpec((Flat(0.6), curb(0.15, down=True), Flat(1.5)), kind="curb")),
    **_randoms("curb-", "curb", "curbs up or down, 0.05-0.25 m, friction 0.55-0.95"),
    "ramp-up": TerrainEntry("ramp", "a 20 deg ramp up, 2 m long, friction 0.65",
                            spec=CourseSpec((Flat(0.6), Ramp(20.0, 2.0), Flat(1.5)), kind="ramp")),
    "ramp-down": TerrainEntry("ramp", "a 20 deg ramp down, 2 m long, friction 0.65",
                              spec=CourseSpec((Flat(0.6), Ramp(20.0, 2.0, down=True), Flat(1.5)), kind="ramp")),
    **_randoms("ramp-", "ramp", "ramps up or down, 5-30 deg, friction 1.15-1.6 x tan(slope)"),
    "mixed": TerrainEntry("mixed", "4 steps up, landing, 4 steps down, 0.12 m curb down, 15 deg ramp up",
                          spec=MIXED_PRESET),
    **_randoms("mixed-", "mixed", "courses of 2-4 obstacles (flights, curbs, ramps)"),
    **_randoms("multi-", "multi", "terrain of a random kind per episode"),
    **_randoms("flights-", "flights", "flights up or down (even odds, the ascent's ranges)"),
    **_randoms("carry-", "carry", "flights up, flights down or mixed courses (a third each)"),
    **_randoms("asymmetric-", "asymmetric", "angled flights up, steps under one track or side slopes (a third "
               "each)"),
    **ANGLED_TERRAINS, **ONE_SIDE_TERRAINS, **SIDE_SLOPE_TERRAINS, **BEYOND_TERRAINS, **ROUGH_TERRAINS,
    "mixed-rough": TerrainEntry("mixed-rough", "the mixed preset with a 2 m rough patch between its flights",
                                spec=MIXED_ROUGH_PRESET),
    **random_entries("mixed-rough-", "mixed-rough", "mixed courses with a 2 m rough patch after one flat",
                     random_mixed_rough),
}
"""Every terrain name the env's ``terrain`` argument and ``--terrain`` accept."""
ASCENT_TERRAINS = {name: e.split for name, e in TERRAINS.items() if e.draw is _stair_flight}
"""The random flights up of the ascent's distribution and the split of each: the names whose draw a user's
``StairDistribution`` may replace (the flights beyond the chair draw their own ranges)."""


def env_id_for(name: str) -> str:
    """The env a named terrain runs on: a flight up on ``FlipperStairs-v0`` (150 steps, as every
    published ascent figure), anything else on ``FlipperTerrain-v0`` (400 steps)."""
    from flipper_rl import ENV_ID, TERRAIN_ENV_ID

    return ENV_ID if TERRAINS[name].kind == "stairs-up" else TERRAIN_ENV_ID


STAIR_OVERRIDES = ("rise_m", "tread_m", "num_steps", "friction")
"""Overrides of a preset (``--rise-m``, ...)."""


def with_overrides(name: str, **overrides) -> StairSpec | CourseSpec | str:
    """The preset ``name`` with some of ``STAIR_OVERRIDES`` changed (None values are ignored): what the
    env's ``terrain`` takes. Without overrides: the preset's spec, or ``name`` itself for a random terrain.

    On a flight (``standard``, ``stairs-down``) all four apply; on a curb ``rise_m`` is its height;
    ``friction`` applies to every preset.

    Raises:
        ValueError: An unknown or random terrain, an override that does not apply to it (naming
            both), or an override value the terrain refuses.
    """
    overrides = {k: v for k, v in overrides.items() if v is not None}
    unknown = sorted(set(overrides) - set(STAIR_OVERRIDES))
    if unknown:
        raise ValueError(f"unknown override(s) {', '.join(unknown)}; allowed: {', '.join(STAIR_OVERRIDES)}")
    if name not in TERRAINS:
        raise ValueError(f"terrain={name!r} is not known; allowed: {', '.join(TERRAINS)}")
    entry = TERRAINS[name]
    if not overrides:
        return entry.spec if entry.spec is not None else name
    if entry.random:
        raise ValueError(f"{', '.join(overrides)} set one terrain; they cannot be used with the random "
                         f"terrain {name!r}")
    spec = entry.spec
    if isinstance(spec, StairSpec):
        return replace(spec, **overrides)
    applicable = {"friction"}
    flights = [s for s in spec.sections if isinstance(s, Flight)]
    if entry.kind in ("stairs-down", "curb"):
        applicable |= {"rise_m"} if entry.kind == "curb" else {"rise_m", "tread_m", "num_steps"}
    refused = sorted(set(overrides) - applicable)
    if refused:
        raise ValueError(f"{', '.join(refused)} do(es) not apply to terrain {name!r} ({entry.kind}); "
                         f"allowed there: {', '.join(sorted(applicable))}")
    sections = spec.sections
    flight_fields = {k: v for k, v in overrides.items() if k != "friction"}
    if flight_fields:
        if entry.kind == "curb":
            new = curb(flight_fields["rise_m"], flights[0].down)
        else:
            new = replace(flights[0], **flight_fields)
        sections = tuple(new if s is flights[0] else s for s in sections)
    return replace(spec, sections=sections, friction=overrides.get("friction", spec.friction))
