"""What the stairs env accepts, checked in one place: its terrain names, timing, start jitter, robot and
reset options. The parts (:mod:`flipper_rl.envs.parts`) call these checks for their fields; the env
(:mod:`flipper_rl.envs.flipper`) keeps the physics and the episode; its observation layout is in
:mod:`flipper_rl.envs.observation`.

Numbers must be finite; ranges are inclusive:

- ``terrain``: a name from :data:`flipper_rl.sim.terrain.catalogue.TERRAINS` (``flipper-rl terrains`` lists
  them: ``"standard"``; ``"random"``, ``"train"``, ``"heldout"`` for flights up drawn per episode,
  see :class:`StairDistribution`; ``"stairs-down"``, ``"curb-up"``, ``"ramp-random"``,
  ``"mixed-heldout"``, ``"multi-train"``, ...), a :class:`StairSpec` or a
  :class:`~flipper_rl.sim.terrain.course.CourseSpec`. ``reset(options={"terrain": spec})`` overrides it for
  one episode (``"stairs"`` is the older name of the same option). ``distribution``: None or a
  :class:`StairDistribution`, for the random flights up only. Long courses need more than the
  150 steps of ``FlipperStairs-v0``: ``flipper_rl/FlipperTerrain-v0`` is the same env with 400.
- ``belt_speed_mps`` 0-1; ``control_dt_s`` 0.01-2, a whole multiple of ``physics_dt_s``
  1e-4-0.01, with at most 1000 physics steps per control step; ``imu_samples_per_step``
  1 to that number of physics steps; ``flip_tilt_deg`` 30-180.
- ``start_x_jitter_m`` 0-0.1 (the shortest approach a flight may have), ``start_y_jitter_m``
  0-0.05 (the side room on the narrowest flight), ``start_yaw_jitter_deg`` 0-30.
- Reward weights: see :class:`RewardWeights` (each 0-1e6, ``stuck_threshold_m`` 0-2);
  ``reward``: ``"paper"``, ``"shaped"`` or ``"comfort"`` (the last with ``physics_dt_s`` at most
  0.004: it samples the seat at 250 Hz or faster).
- ``robot``: a preset name, a ``.toml`` file, a ``.urdf`` / ``.xacro`` file or a RobotDescription, no
  wider than ``b-free``; ``robot_map``: None, or the map file (TOML) a URDF or xacro ``robot`` needs
  (and only such a robot takes); ``render_width`` / ``render_height``: whole numbers 16-4096 (px).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from flipper_rl.envs.actions import check_action  # noqa: F401  (re-exported: the env's action check)
from flipper_rl.sim.robot import ROBOT_WIDTH_M
from flipper_rl.sim.robot_description import RobotDescription, load_robot
from flipper_rl.sim.terrain.base import LIMITS
from flipper_rl.sim.terrain.catalogue import ASCENT_TERRAINS, TERRAINS
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.side_slope import SideSlopeSpec
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec
from flipper_rl.validation import check_instance, check_number, check_typed, show

RANDOM_TERRAINS = ASCENT_TERRAINS
"""Terrain names that draw a flight up of the ascent's distribution per episode, and the split each draws
from (the flights beyond the chair, ``beyond-*``, draw through their catalogue entry)."""
TERRAIN_NAMES = tuple(TERRAINS)
"""Every accepted ``terrain`` name (:data:`flipper_rl.sim.terrain.catalogue.TERRAINS`)."""
TERRAIN_TYPES = (StairSpec, CourseSpec, SideSlopeSpec)
"""Terrain objects ``terrain`` and ``reset(options={"terrain": ...})`` accept."""
RESET_OPTIONS = ("terrain", "stairs")
"""Keys ``reset(options=...)`` accepts."""
MAX_SUBSTEPS = 1000
"""Most physics steps per control step (the default has 100): keeps a step under ~50 ms."""
MAX_START_X_JITTER_M = LIMITS["approach_m"][0]
"""Largest start-position jitter along x: the shortest approach allowed, so the front of the tracks
never starts on or past the first riser."""
MAX_START_Y_JITTER_M = round((LIMITS["width_m"][0] - ROBOT_WIDTH_M) / 2, 9)  # unrounded: 0.049999...
"""Largest start-position jitter along y: on the narrowest flight allowed, the robot still starts
wholly in front of it."""
MAX_START_YAW_JITTER_DEG = 30.0
"""Largest start-heading jitter. The belts cannot steer, so a heading error carries the robot
sideways by tan(yaw) per metre forward: at 30 deg, driving from the centre line of the standard flight,
it meets the first riser 0.35 m off-centre, still within that flight's 0.40 m of lateral room."""
RENDER_PX_LIMITS = {"ge": 16, "le": 4096}
"""Accepted ``render_width`` / ``render_height`` (px)."""


def check_terrain(terrain: Any, distribution: Any) -> StairDistribution:
    """The distribution the env's random flights up draw from, for a checked ``terrain`` and ``distribution``.

    Returns:
        ``distribution``, or without one the default distribution restricted to the split a random
        terrain name draws from (every split for any other terrain).

    Raises:
        ValueError: A ``terrain`` that is not a known name or a terrain object; a ``distribution`` that
            is not a StairDistribution, or given for a terrain other than the random flights up.
    """
    if not (isinstance(terrain, TERRAIN_TYPES) or (isinstance(terrain, str) and terrain in TERRAIN_NAMES)):
        raise ValueError(f"terrain={show(terrain)}; allowed: {', '.join(TERRAIN_NAMES)}, a StairSpec, a "
                         "CourseSpec or a SideSlopeSpec")
    check_instance("distribution", distribution, StairDistribution, optional=True)
    if distribution is not None and terrain not in RANDOM_TERRAINS:
        raise ValueError(f"distribution applies to the random flights up ({', '.join(RANDOM_TERRAINS)}), "
                         f"not to terrain={show(terrain)}")
    if distribution is None:
        distribution = StairDistribution(split=RANDOM_TERRAINS.get(terrain, "all")
                                         if isinstance(terrain, str) else "all")
    return distribution


def check_robot(robot: Any, robot_map: Any = None) -> RobotDescription:
    """The env's robot: a preset name, a ``.toml`` path, a URDF or xacro path with its map file
    ``robot_map`` or a :class:`RobotDescription`, no wider than the default robot (the terrain catalogue's
    narrowest flight leaves it 0.1 m of room).

    Raises:
        ValueError: An unknown name, a bad file (naming it), a ``robot_map`` without a URDF ``robot`` or a
            URDF without one, or a robot too wide for the terrains.
    """
    desc = load_robot(robot, robot_map)
    if desc.width_m > ROBOT_WIDTH_M + 1e-9:
        raise ValueError(f"robot {desc.name!r} is {desc.width_m:.3f} m wide over the flippers; allowed: at most "
                         f"{ROBOT_WIDTH_M} m (the terrains' narrowest flight is {ROBOT_WIDTH_M + 0.1:.2f} m)")
    return desc


def check_start_jitter(x_m: Any, y_m: Any, yaw_deg: Any) -> tuple[float, float, float]:
    """The start jitter ``(x_m, y_m, yaw_deg)`` as plain floats: each within 0 and its ``MAX_START_*`` limit.

    Raises:
        ValueError: Naming the first value out of its range.
    """
    x_m = check_number("start_x_jitter_m", x_m, ge=0.0, le=MAX_START_X_JITTER_M)
    y_m = check_number("start_y_jitter_m", y_m, ge=0.0, le=MAX_START_Y_JITTER_M)
    yaw_deg = check_number("start_yaw_jitter_deg", yaw_deg, ge=0.0, le=MAX_START_YAW_JITTER_DEG)
    return float(x_m), float(y_m), float(yaw_deg)


def check_timing(control_dt_s: float, physics_dt_s: float, imu_samples_per_step: Any) -> tuple[int, list[int]]:
    """Physics steps per control step, and how many run between IMU samples (as even as the division
    allows), for already range-checked ``control_dt_s`` / ``physics_dt_s``.

    Raises:
        ValueError: A control step that is not a whole number of physics steps, or holds more than
            :data:`MAX_SUBSTEPS`; more IMU samples than physics steps (each naming the values).
    """
    substeps = control_dt_s / physics_dt_s
    if abs(substeps - round(substeps)) > 1e-6:
        raise ValueError(f"control_dt_s={control_dt_s} must be a whole multiple of physics_dt_s={physics_dt_s}")
    n_substeps = int(round(substeps))
    if n_substeps > MAX_SUBSTEPS:
        raise ValueError(
            f"control_dt_s={control_dt_s} / physics_dt_s={physics_dt_s} = {n_substeps} physics steps "
            f"per control step; allowed: at most {MAX_SUBSTEPS} (lengthen physics_dt_s or shorten control_dt_s)"
        )
    samples = check_typed("imu_samples_per_step", int, imu_samples_per_step, {"ge": 1})
    if samples > n_substeps:
        raise ValueError(
            f"imu_samples_per_step={samples!r}; allowed: 1 to {n_substeps}, the physics "
            f"steps of a control step (control_dt_s={control_dt_s} / physics_dt_s={physics_dt_s})"
        )
    base, extra = divmod(n_substeps, samples)
    return n_substeps, [base + (i < extra) for i in range(samples)]


def episode_terrain(options: Any, terrain: str | StairSpec | CourseSpec, distribution: StairDistribution,
                    rng: np.random.Generator) -> StairSpec | CourseSpec:
    """The terrain of the next episode: ``options["terrain"]`` (or its older name ``"stairs"``) if
    given, else the env's ``terrain`` (an object as it is; a name drawn with ``rng``).

    Raises:
        ValueError: ``options`` not a dict, with unknown keys, both names, or a value that is not a terrain.
    """
    if options is None:
        options = {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options={show(options)} is a {type(options).__name__}; allowed: None or a dict "
                         f"with keys {', '.join(map(repr, RESET_OPTIONS))}")
    unknown = [key for key in options if key not in RESET_OPTIONS]
    if unknown:
        raise ValueError(f"options has unknown keys {', '.join(map(show, unknown))}; allowed: "
                         f"{', '.join(map(repr, RESET_OPTIONS))}")
    if "terrain" in options and "stairs" in options:
        raise ValueError("options has both 'terrain' and 'stairs' (the same option); give one")
    key = "stairs" if "stairs" in options else "terrain"
    spec = options.get(key)
    if spec is None:
        if isinstance(terrain, TERRAIN_TYPES):
            spec = terrain
        elif terrain in RANDOM_TERRAINS:
            spec = distribution.sample(rng)
        else:
            spec = TERRAINS[terrain].sample(rng)
    if not isinstance(spec, TERRAIN_TYPES):
        raise ValueError(f"options[{key!r}]={show(spec)} must be a StairSpec or a CourseSpec (or a SideSlopeSpec)")
    return spec
