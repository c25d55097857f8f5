"""Multi-terrain courses: geometry against ray casts, splits, presets, episode rules, CLI."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import flipper_rl
from flipper_rl.cli.app import app
from flipper_rl.control.evaluation import run_episode
from flipper_rl.control.reference import ScriptedController
from flipper_rl.envs.flipper import FlipperStairsEnv
from flipper_rl.envs.observation import flip_direction
from flipper_rl.sim.privileged import PRIVILEGED_FIELDS
from flipper_rl.sim.robot import CHASSIS_HEIGHT_M, TRACK_HALF_LENGTH_M
from flipper_rl.sim.scene import build_model
from flipper_rl.sim.terrain.angled import AngledStairSpec
from flipper_rl.sim.terrain.base import Feature, TerrainSpec
from flipper_rl.sim.terrain.catalogue import (
    ALL_KINDS,
    CURB_FRICTION,
    KINDS,
    MIXTURES,
    RAMP_FRICTION_RATIO,
    RAMP_SLOPE_DEG,
    SIDED_KINDS,
    TERRAINS,
    random_curb,
    random_flights,
    random_ramp,
    random_stairs_down,
    with_overrides,
)
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.one_side import OneSideCourse
from flipper_rl.sim.terrain.rough import RoughCourse
from flipper_rl.sim.terrain.sections import Flat, Flight, Ramp, curb
from flipper_rl.sim.terrain.side_slope import SideSlopeSpec
from flipper_rl.sim.terrain.stairs import StairSpec

PRESET_NAMES = [name for name, e in TERRAINS.items() if not e.random]


def surface_by_ray(model: mujoco.MjModel, x_m: float, y_m: float = 0.0) -> float:
    """Height of the first terrain geom under (x, y), found by casting a ray straight down."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geomid = np.zeros(1, np.int32)
    # geomgroup: only group 0 (terrain and robot); the robot is far behind any x used here.
    dist = mujoco.mj_ray(model, data, np.array([x_m, y_m, 10.0]), np.array([0.0, 0.0, -1.0]),
                         np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, geomid)
    return 10.0 - dist


def course_points(spec) -> list[float]:
    """x positions to probe: mid-tread / mid-piece points away from every edge."""
    xs = []
    for f in spec.features():
        if f.num_steps:
            tread = f.tread_m
            first = f.x_start + tread / 2 if f.up else f.x_start - tread / 2
            xs += [first + i * tread for i in range(f.num_steps)]
        else:
            xs += [f.x_start + 0.25 * (f.x_end - f.x_start), f.x_start + 0.75 * (f.x_end - f.x_start)]
    return [*xs, spec.goal_x]


@pytest.mark.parametrize("name", ["stairs-down", "curb-up", "curb-down", "ramp-up", "ramp-down", "mixed"])
def test_the_compiled_surface_is_the_profile(name):
    """The MJCF and floor_height() agree, probed by rays (an independent reading of the geometry)."""
    spec = TERRAINS[name].spec
    model = build_model(spec)
    for x in course_points(spec):
        assert surface_by_ray(model, x) == pytest.approx(spec.floor_height(x), abs=2e-3), x
    # The start platform reaches under and behind the robot at the start height.
    for x in (-1.0, 0.0, 0.4):
        assert surface_by_ray(model, x) == pytest.approx(spec.start_height_m, abs=1e-6)


def test_a_descent_is_the_mirror_of_the_ascent():
    up, down = StairSpec(), TERRAINS["stairs-down"].spec
    (f_up,), (f_down,) = up.features(), down.features()
    assert down.start_height_m == pytest.approx(up.height_m) and down.goal_height_m == 0.0
    assert f_down.rise_m == pytest.approx(-up.rise_m) and f_down.num_steps == up.num_steps
    assert f_down.slope_rad == pytest.approx(f_up.slope_rad)
    # n drops, the first one tread past the approach, the last one n - 1 treads later.
    assert f_down.x_start == pytest.approx(TRACK_HALF_LENGTH_M + 0.6 + 0.29)
    assert f_down.x_end - f_down.x_start == pytest.approx(5 * 0.29)
    for i in range(6):
        x_before, x_after = f_down.x_start + i * 0.29 - 0.01, f_down.x_start + i * 0.29 + 0.01
        assert down.floor_height(x_before) - down.floor_height(x_after) == pytest.approx(0.17)


def test_a_ramp_has_its_slope():
    spec = TERRAINS["ramp-up"].spec
    (f,) = spec.features()
    x0, x1 = f.x_start + 0.3, f.x_end - 0.3
    slope = math.atan2(spec.floor_height(x1) - spec.floor_height(x0), x1 - x0)
    assert math.degrees(slope) == pytest.approx(20.0) and f.num_steps == 0 and f.up
    model = build_model(spec)
    measured = math.atan2(surface_by_ray(model, x1) - surface_by_ray(model, x0), x1 - x0)
    assert math.degrees(measured) == pytest.approx(20.0, abs=0.1)


def test_a_course_that_starts_down_starts_on_a_platform():
    spec = CourseSpec((Flat(0.6), curb(0.2, down=True), Flat(1.0), Ramp(10.0, 1.0, down=True), Flat(1.0)))
    assert spec.goal_height_m == 0.0
    assert spec.start_height_m == pytest.approx(0.2 + math.tan(math.radians(10.0)))
    env = FlipperStairsEnv(terrain=spec)
    _, info = env.reset(seed=0)
    # Settled on the platform, not dropped onto the floor from above (nor sunk into it).
    assert info["z_m"] == pytest.approx(spec.start_height_m + CHASSIS_HEIGHT_M, abs=0.01)


@pytest.mark.parametrize("bad, message", [
    (dict(sections=(Flight(), Flat(1.0))), "start with a Flat"),
    (dict(sections=(Flat(1.0), Flight())), "end with a Flat"),
    (dict(sections=(Flat(1.0), "stairs", Flat(1.0))), r"sections\[1\]"),
    (dict(sections=(Flat(1.0),)), "sections="),
    (dict(sections=(Flat(0.6), Flight(), Flat(0.5))), "goal_distance_m"),
    (dict(friction=0.0), "friction"),
    (dict(kind=""), "kind"),
])
def test_bad_courses_are_refused_by_name(bad, message):
    with pytest.raises(ValueError, match=message):
        CourseSpec(**bad)


@pytest.mark.parametrize("make, message", [
    (lambda: Flat(0.0), "length_m"), (lambda: Flight(rise_m=0.5), "rise_m"),
    (lambda: Flight(num_steps=2.5), "num_steps"),
    (lambda: Flight(rise_m=0.25, tread_m=0.15), "slope"), (lambda: curb(0.5), "height_m"),
    (lambda: Flight(num_steps=2, rise_m=0.3), "rise_m"),  # only a single step may pass a flight's 0.25 m
    (lambda: Ramp(slope_deg=45.0), "slope_deg"), (lambda: Ramp(length_m=float("nan")), "length_m"),
    (lambda: Flight(down="yes"), "down"),
])
def test_bad_sections_are_refused_by_name(make, message):
    with pytest.raises(ValueError, match=message):
        make()


# --- splits -----------------------------------------------------------------------------------

def _quarter(value: float, lo: float, hi: float) -> int:
    """The quarter of [lo, hi] that holds value (the test's own arithmetic, not the module's)."""
    return int(np.floor((value - lo) / (hi - lo) * 4)) if value < hi else 3


def _curb_colour(spec: CourseSpec) -> int:
    height = next(s for s in spec.sections if isinstance(s, Flight)).rise_m
    return (_quarter(height, 0.05, 0.25) + _quarter(spec.friction, *CURB_FRICTION)) % 2


def _ramp_colour(spec: CourseSpec) -> int:
    ramp = next(s for s in spec.sections if isinstance(s, Ramp))
    ratio = spec.friction / math.tan(math.radians(ramp.slope_deg))
    return (_quarter(ramp.slope_deg, *RAMP_SLOPE_DEG) + _quarter(ratio, *RAMP_FRICTION_RATIO)) % 2


def _descent_colour(spec: CourseSpec) -> int:
    f = next(s for s in spec.sections if isinstance(s, Flight))
    ratio = spec.friction / (f.rise_m / f.tread_m)
    return (_quarter(f.rise_m, 0.12, 0.20) + _quarter(f.tread_m, 0.25, 0.35) + _quarter(ratio, 1.08, 1.30)) % 2


@pytest.mark.parametrize("draw, colour", [(random_curb, _curb_colour), (random_ramp, _ramp_colour),
                                          (random_stairs_down, _descent_colour)])
def test_train_and_heldout_draw_from_opposite_cells(draw, colour):
    rng = np.random.default_rng(0)
    train = {colour(draw(rng, "train")) for _ in range(40)}
    heldout = {colour(draw(rng, "heldout")) for _ in range(40)}
    assert len(train) == 1 and len(heldout) == 1 and train != heldout
    both = {colour(draw(rng, "all")) for _ in range(40)}
    assert both == {0, 1}


def _ascent_colour(spec: StairSpec) -> int:
    return (_quarter(spec.rise_m, 0.12, 0.20) + _quarter(spec.tread_m, 0.25, 0.35)
            + _quarter(spec.friction / (spec.rise_m / spec.tread_m), 1.08, 1.30)) % 2


def test_flights_draw_up_and_down_each_from_its_split():
    rng, colours = np.random.default_rng(0), {}
    for split in ("train", "heldout"):
        drawn = [random_flights(rng, split) for _ in range(60)]
        kinds = [spec.kind for spec in drawn]
        assert 20 <= kinds.count("stairs-up") <= 40 and set(kinds) == {"stairs-up", "stairs-down"}
        # flights up and down share one checkerboard: a split is one colour of it, either way
        colours[split] = {_ascent_colour(s) if s.kind == "stairs-up" else _descent_colour(s) for s in drawn}
        assert len(colours[split]) == 1
    assert colours["train"] != colours["heldout"]
    assert TERRAINS["flights-heldout"].kind == "flights" and MIXTURES["flights"][0] is random_flights


def test_asymmetric_draws_each_sided_kind_exactly_as_its_own_terrain_would_from_the_split():
    kinds = set()
    for split in ("train", "heldout"):
        for seed in range(30):
            spec = TERRAINS[f"asymmetric-{split}"].sample(np.random.default_rng(seed))
            again = np.random.default_rng(seed)
            kind = tuple(SIDED_KINDS)[int(again.integers(len(SIDED_KINDS)))]
            assert spec.kind == kind and spec == SIDED_KINDS[kind](again, split)  # the kind's own draw and split
            kinds.add(kind)
    assert kinds == set(SIDED_KINDS) == {"stairs-yaw", "side-step", "side-slope"}
    assert TERRAINS["asymmetric-heldout"].kind == "asymmetric" and MIXTURES["asymmetric"][1] == tuple(SIDED_KINDS)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from([n for n, e in TERRAINS.items() if e.random]))
def test_every_random_terrain_is_valid_and_seeded(seed, name):
    entry = TERRAINS[name]
    a, b = entry.sample(np.random.default_rng(seed)), entry.sample(np.random.default_rng(seed))
    assert a == b
    assert a.kind in ALL_KINDS and a.goal_x > 0 and a.friction > 0
    assert a.kind in (MIXTURES[entry.kind][1] if entry.kind in MIXTURES else (entry.kind,))
    xml = a.mjcf()
    assert xml.count('name="goal"') == 1
    model = build_model(a)  # compiles (a 5 mm platform once did not)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=20)
    assert not any(w.number for w in data.warning)
    assert surface_by_ray(model, a.goal_x) == pytest.approx(a.floor_height(a.goal_x), abs=2e-3)


def test_both_terrain_types_and_every_kind_of_the_catalogue_are_terrain_specs():
    """StairSpec and CourseSpec offer the TerrainSpec interface; every kind draws (or fixes) one."""
    assert isinstance(StairSpec(), TerrainSpec) and isinstance(CourseSpec(), TerrainSpec)
    assert not isinstance(Flat(), TerrainSpec)  # the check is not vacuous
    drawn: dict[str, set[type]] = {}
    for seed in range(4):
        for entry in TERRAINS.values():
            spec = entry.sample(np.random.default_rng(seed))
            assert isinstance(spec, TerrainSpec), entry
            assert spec.features() and all(isinstance(f, Feature) for f in spec.features())
            assert spec.floor_height(0.0) == pytest.approx(spec.start_height_m)
            # the goal's height is the lowest surface under the goal line (on a profile: the same all across)
            across = np.linspace(-spec.width_m / 2, spec.width_m / 2, 9)
            assert min(spec.floor_height(spec.goal_x, y) for y in across) == pytest.approx(spec.goal_height_m)
            assert isinstance(spec.mjcf(), str) and isinstance(spec.friction, float)
            drawn.setdefault(spec.kind, set()).add(type(spec))
    assert set(drawn) == set(ALL_KINDS) and set(KINDS) < set(ALL_KINDS)
    assert drawn.pop("stairs-up") == {StairSpec} and drawn.pop("stairs-yaw") == {AngledStairSpec}
    assert drawn.pop("side-step") == {OneSideCourse} and drawn.pop("side-slope") == {SideSlopeSpec}
    assert drawn.pop("rough") == drawn.pop("mixed-rough") == {RoughCourse}
    assert all(types == {CourseSpec} for types in drawn.values())


# --- episodes -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", PRESET_NAMES)
def test_the_scripted_controller_crosses_each_preset(name):
    env = gym.make(flipper_rl.TERRAIN_ENV_ID, terrain=name)
    result = run_episode(env, ScriptedController(), seed=3)
    assert result.success and not result.flipped, name
    assert result.terrain_kind == TERRAINS[name].kind
    model, data = env.unwrapped.model, env.unwrapped.data
    assert not any(w.number for w in data.warning), f"MuJoCo warnings on {name}"
    assert model.nbody > 1


def test_flat_flippers_stall_where_flippers_matter_and_not_where_they_do_not():
    from flipper_rl.control.reference import make_controller

    env = gym.make(flipper_rl.TERRAIN_ENV_ID, terrain=with_overrides("curb-up", rise_m=0.25))
    assert not run_episode(env, make_controller("flat"), seed=0).success  # a 0.25 m curb needs them
    assert run_episode(env, ScriptedController(), seed=0).success
    env = gym.make(flipper_rl.TERRAIN_ENV_ID, terrain="ramp-up")
    assert run_episode(env, make_controller("flat"), seed=0).success  # a 20 deg ramp does not


def _pose(env: FlipperStairsEnv, axis: tuple[float, float, float], angle_deg: float) -> str:
    env.reset(seed=0)
    half = math.radians(angle_deg) / 2
    quat = np.array([math.cos(half), *(math.sin(half) * np.asarray(axis))])
    env.data.qpos[env.robot.root_qpos + 3: env.robot.root_qpos + 7] = quat
    mujoco.mj_forward(env.model, env.data)
    return flip_direction(env.robot.rotation)


def test_flip_direction_names_the_way_it_went_over():
    env = FlipperStairsEnv(terrain="stairs-down")
    assert _pose(env, (0, 1, 0), 120) == "nose"  # +y rotation pitches the nose down
    assert _pose(env, (0, 1, 0), -120) == "back"
    assert _pose(env, (1, 0, 0), 120) == "side"


def test_the_front_camera_sees_the_drop_off_from_the_top_landing():
    """From the top landing the rays beyond the edge reach the treads below: they read farther
    than the same rays over a level floor."""
    level = FlipperStairsEnv(terrain=CourseSpec((Flat(0.6), Flat(3.0)), kind="flat"))
    down = FlipperStairsEnv(terrain="stairs-down")
    flat_obs, _ = level.reset(seed=0)
    down_obs, _ = down.reset(seed=0)
    d_flat, d_down = flat_obs["front_depth"][-1], down_obs["front_depth"][-1]
    beyond = slice(8, 26)  # these rows meet the level floor 1.1-4.5 m ahead, past the 0.6 m approach
    assert np.all(d_flat[beyond] > 0)
    farther = (d_down[beyond] == 0) | (d_down[beyond] > d_flat[beyond] + 0.1)  # no reading: past 4.5 m
    assert farther.mean() > 0.8
    near = slice(30, 34)  # the landing right ahead: the same
    assert np.allclose(d_down[near], d_flat[near], atol=0.05)


def test_privileged_state_describes_the_current_obstacle():
    env = FlipperStairsEnv(terrain="stairs-down", privileged=True)
    obs, _ = env.reset(seed=0)
    p = dict(zip(PRIVILEGED_FIELDS, obs["privileged"], strict=True))
    (f,) = env.stairs.features()
    assert p["rise_m"] == pytest.approx(-0.17) and p["num_steps"] == 6
    assert p["to_top_edge_m"] == pytest.approx(f.x_end - env.robot.position[0], abs=1e-5)
    assert p["height_above_floor_m"] == pytest.approx(CHASSIS_HEIGHT_M, abs=0.01)


# --- presets, overrides, CLI ---------------------------------------------------------------------

def test_overrides_reach_the_preset_or_are_refused_by_name():
    assert with_overrides("stairs-down", num_steps=3, friction=0.9).features()[0].num_steps == 3
    assert with_overrides("stairs-down", num_steps=3, friction=0.9).friction == 0.9
    assert with_overrides("curb-down", rise_m=0.2).start_height_m == pytest.approx(0.2)
    assert with_overrides("standard", rise_m=0.15).rise_m == 0.15
    with pytest.raises(ValueError, match="tread_m.*'ramp-up'"):
        with_overrides("ramp-up", tread_m=0.3)
    with pytest.raises(ValueError, match="random terrain 'mixed-random'"):
        with_overrides("mixed-random", friction=0.5)
    assert with_overrides("curb-up", rise_m=0.3).height_m == pytest.approx(0.3)  # a single step may pass 0.25
    with pytest.raises(ValueError, match="height_m"):
        with_overrides("curb-up", rise_m=0.5)
    with pytest.raises(ValueError, match="not known"):
        with_overrides("everest")


def test_terrains_cli_lists_every_name_as_json():
    result = CliRunner().invoke(app, ["terrains", "--json"])
    assert result.exit_code == 0, result.output
    listing = json.loads(result.output.strip().splitlines()[-1])
    assert set(listing) == set(TERRAINS)
    assert listing["stairs-down-heldout"] == {"kind": "stairs-down", "random": True, "split": "heldout",
                                              "description": TERRAINS["stairs-down-heldout"].description}
    assert listing["mixed"]["random"] is False and listing["mixed"]["split"] is None


def test_eval_cli_runs_a_course_with_its_overrides():
    result = CliRunner().invoke(app, ["eval", "--terrain", "curb-down", "--rise-m", "0.1", "--episodes", "1",
                                      "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["env"] == flipper_rl.TERRAIN_ENV_ID and summary["terrain"] == "curb-down"
    assert summary["success_rate"] == 1.0
    bad = CliRunner().invoke(app, ["eval", "--terrain", "ramp-up", "--num-steps", "3"])
    assert bad.exit_code == 2 and "--num-steps" in bad.output


def test_a_piece_lower_than_the_edge_rounding_still_compiles():
    """A flat a few mm high (up a 0.05 m curb, then down a ramp) once failed to compile: its
    rounded end had a negative height."""
    spec = CourseSpec((Flat(0.6), curb(0.05), Flat(1.0), Ramp(2.6, 1.0, down=True), Flat(1.5)))
    assert 0 < spec.goal_height_m < 0.01
    model = build_model(spec)
    assert surface_by_ray(model, spec.goal_x) == pytest.approx(spec.goal_height_m, abs=2e-5)  # MJCF: 5 decimals
