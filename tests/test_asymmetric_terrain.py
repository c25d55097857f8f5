"""Ground that differs left and right: flights met at an angle, steps under one track, and roll-overs
told from pitch-overs."""

from __future__ import annotations

import json
import math
import re

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_course import surface_by_ray  # the ray cast down to the terrain, shared
from typer.testing import CliRunner

import flipper_rl
from flipper_rl.cli.app import app
from flipper_rl.control.eval_table import format_table
from flipper_rl.control.evaluation import EpisodeResult, summarize
from flipper_rl.envs.flipper import FlipperStairsEnv
from flipper_rl.envs.observation import flip_axis, flip_direction
from flipper_rl.sim.privileged import PRIVILEGED_FIELDS
from flipper_rl.sim.scene import build_model
from flipper_rl.sim.terrain.angled import AngledStairSpec, random_angled_stairs
from flipper_rl.sim.terrain.catalogue import ASYMMETRIC_KINDS, KINDS, TERRAINS, env_id_for
from flipper_rl.sim.terrain.one_side import OneSideCourse, random_side_step, side_step
from flipper_rl.sim.terrain.sections import Flat, curb
from flipper_rl.sim.terrain.stairs import StairSpec

# The documented ranges, re-derived here (not through the modules' constants): each axis is cut into
# 4 equal cells, and a split is one colour of the checkerboard (train: odd sums of the cell indices).
ANGLED_GRID = {"rise_m": (0.12, 0.20), "tread_m": (0.25, 0.35), "friction_ratio": (1.08, 1.30),
               "abs_yaw_deg": (10.0, 30.0)}
SIDE_GRID = {"height_m": (0.05, 0.20), "top_m": (1.2, 2.4), "friction": (0.55, 0.95)}


def _cells(values: tuple[float, ...], grid: dict) -> tuple[int, ...]:
    out = []
    for value, (lo, hi) in zip(values, grid.values(), strict=True):
        assert lo <= value <= hi, (value, lo, hi)
        edges = np.linspace(lo, hi, 5)
        out.append(min(int(np.searchsorted(edges, value, side="right")) - 1, 3))
    return tuple(out)


def _angled_cell(s: AngledStairSpec) -> tuple[int, ...]:
    return _cells((s.rise_m, s.tread_m, s.friction * s.tread_m / s.rise_m, abs(s.yaw_deg)), ANGLED_GRID)


def _side_cell(s: OneSideCourse) -> tuple[int, ...]:
    up, top, down = s.sections[1], s.sections[2], s.sections[3]
    assert up.rise_m == down.rise_m and not up.down and down.down
    return _cells((up.rise_m, top.length_m + up.tread_m + down.tread_m, s.friction), SIDE_GRID)


DRAWS = {"stairs-yaw": (random_angled_stairs, _angled_cell), "side-step": (random_side_step, _side_cell)}


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(sorted(DRAWS)),
       split=st.sampled_from(["all", "train", "heldout"]))
def test_every_draw_is_seeded_in_range_and_of_its_split(seed, kind, split):
    draw, cell = DRAWS[kind]
    a, b = draw(np.random.default_rng(seed), split), draw(np.random.default_rng(seed), split)
    assert a == b and a.kind == kind
    parity = sum(cell(a)) % 2  # _cells asserts every value within its documented range
    if split != "all":
        assert parity == (1 if split == "train" else 0)
    if kind == "stairs-yaw":
        assert 3 <= a.num_steps <= 8 and a.width_m == 4.0
    else:
        assert a.side in ("left", "right")


@pytest.mark.parametrize("kind", sorted(DRAWS))
def test_train_and_heldout_are_complementary_halves_and_all_draws_from_both(kind):
    draw, cell = DRAWS[kind]
    rng = np.random.default_rng(0)
    n_cells = 4 ** len(ANGLED_GRID if kind == "stairs-yaw" else SIDE_GRID)
    cells = {split: {cell(draw(rng, split)) for _ in range(40 * n_cells // 2)} for split in ("train", "heldout")}
    assert not cells["train"] & cells["heldout"]
    assert len(cells["train"]) == len(cells["heldout"]) == n_cells // 2  # each half covered
    assert {sum(c) % 2 for c in cells["train"]} == {1} and {sum(c) % 2 for c in cells["heldout"]} == {0}
    both = [draw(rng, "all") for _ in range(200)]
    assert {sum(cell(s)) % 2 for s in both} == {0, 1}
    # the side (left or right) is drawn apart from the split: both halves meet both sides
    sides = {(s.yaw_deg > 0) if kind == "stairs-yaw" else s.side for s in (draw(rng, "heldout") for _ in range(60))}
    assert len(sides) == 2
    with pytest.raises(ValueError, match="split"):
        draw(rng, "test")


@pytest.mark.parametrize("kwargs, field", [
    (dict(yaw_deg=36.0), "yaw_deg"), (dict(yaw_deg=-36.0), "yaw_deg"), (dict(yaw_deg=float("nan")), "yaw_deg"),
    (dict(yaw_deg="left"), "yaw_deg"), (dict(width_m=1.6, yaw_deg=25.0), "yaw_deg=25.0 with width_m=1.6"),
    (dict(approach_m=0.1, yaw_deg=30.0), "approach_m=0.1 with yaw_deg=30.0"), (dict(rise_m=0.3), "rise_m"),
])
def test_angled_flight_refusals_name_the_field_and_range(kwargs, field):
    with pytest.raises(ValueError, match=field) as err:
        AngledStairSpec(**kwargs)
    assert "\n" not in str(err.value) and "allowed" in str(err.value)


def test_the_path_check_is_the_flights_width():
    """The widest angle a flight accepts is the one its refusal names: just under it passes, just over fails."""
    with pytest.raises(ValueError, match="yaw_deg") as err:
        AngledStairSpec(width_m=2.0, yaw_deg=30.0)
    limit = float(re.search(r"\|yaw_deg\| <= (\d+\.\d)", str(err.value)).group(1))
    assert 5.0 < limit < 30.0
    AngledStairSpec(width_m=2.0, yaw_deg=limit - 0.1)
    with pytest.raises(ValueError, match="yaw_deg"):
        AngledStairSpec(width_m=2.0, yaw_deg=-(limit + 0.1))


@pytest.mark.parametrize("make, field", [
    (lambda: OneSideCourse(side="middle"), "side"),
    (lambda: OneSideCourse((Flat(0.6), curb(0.1, down=True), Flat(1.5))), "sections start 0.100 m above"),
    (lambda: side_step(0.12, 0.5, "left"), "top_m"),
    (lambda: side_step(0.5, 1.8, "left"), "height_m"),
    (lambda: side_step(0.12, 1.8, "up"), "side"),
])
def test_one_side_refusals_name_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()



@pytest.mark.parametrize("side, sign", [("left", 1.0), ("right", -1.0)])
def test_a_side_step_is_raised_under_one_track_only(side, sign):
    spec = side_step(0.15, 1.8, side)
    model = build_model(spec)
    up, down = spec.features()
    assert up.up and not down.up and up.rise_m == pytest.approx(0.15) and down.rise_m == pytest.approx(-0.15)
    x_top = (up.x_start + down.x_start) / 2
    for y in (0.2, 0.27, 0.6):  # the raised side's track (0.27 m off centre on b-free) and beyond
        assert surface_by_ray(model, x_top, sign * y) == pytest.approx(0.15, abs=1e-4)
        assert surface_by_ray(model, x_top, -sign * y) == pytest.approx(0.0, abs=1e-4)
    assert spec.floor_height(x_top) == pytest.approx(0.075)  # the mean of the two sides
    assert spec.floor_height(spec.goal_x) == spec.goal_height_m == 0.0
    assert surface_by_ray(model, spec.goal_x, sign * 0.3) == pytest.approx(0.0, abs=1e-6)  # down again at the goal


def test_an_angled_flight_is_its_flight_met_at_an_angle():
    spec = AngledStairSpec(yaw_deg=-25.0)
    flight = StairSpec(**{k: v for k, v in spec.to_dict().items() if k != "yaw_deg"})
    assert spec.mjcf() == flight.mjcf() and spec.features() == flight.features()
    assert spec.start_yaw_rad == pytest.approx(math.radians(-25.0))
    # the straight path from the start to the goal line is centred on the flight
    end_y = spec.start_y_m + spec.goal_x * math.tan(spec.start_yaw_rad)
    assert end_y == pytest.approx(-spec.start_y_m) and spec.start_y_m > 0
    model = build_model(spec)
    for y in (-1.5, 0.0, 1.5):
        x = spec.first_riser_x + 2.5 * spec.tread_m
        assert surface_by_ray(model, x, y) == pytest.approx(spec.floor_height(x), abs=1e-4)


def test_the_env_starts_on_the_terrains_pose_and_the_privileged_state_reads_it():
    spec = AngledStairSpec(yaw_deg=22.0)
    env = FlipperStairsEnv(terrain=spec, privileged=True, start_x_jitter_m=0.0, start_y_jitter_m=0.0,
                           start_yaw_jitter_deg=0.0)
    obs, _ = env.reset(seed=0)
    p = dict(zip(PRIVILEGED_FIELDS, obs["privileged"], strict=True))
    assert p["yaw_rad"] == pytest.approx(math.radians(22.0), abs=2e-3)
    assert p["y_m"] == pytest.approx(spec.start_y_m, abs=5e-3)
    assert p["x_m"] == pytest.approx(-(spec.first_riser_x), abs=5e-3)  # x from the first riser, along +x
    assert p["to_top_edge_m"] == pytest.approx(spec.top_edge_x - env.robot.position[0], abs=1e-5)
    assert p["rise_m"] == pytest.approx(spec.rise_m) and p["num_steps"] == spec.num_steps
    # a flight met head on starts as it always did
    env = FlipperStairsEnv(terrain="standard", privileged=True, start_yaw_jitter_deg=0.0, start_y_jitter_m=0.0)
    obs, _ = env.reset(seed=0)
    assert abs(obs["privileged"][PRIVILEGED_FIELDS.index("yaw_rad")]) < 2e-3


def test_the_privileged_roll_and_floor_height_on_a_side_step():
    """Halfway along the step under the left track, the chassis rolls right-side down (roll > 0: left up),
    and its height above the two sides' mean is its height on level ground."""
    env = FlipperStairsEnv(terrain="side-step", privileged=True)
    obs, _ = env.reset(seed=0)
    level = dict(zip(PRIVILEGED_FIELDS, obs["privileged"], strict=True))
    spec = env.stairs
    up, down = spec.features()
    from flipper_rl.control.reference import ScriptedController

    controller = ScriptedController()
    while env.robot.position[0] < (up.x_end + down.x_start) / 2:
        obs, _, terminated, _, _ = env.step(controller.act(obs, env))
        assert not terminated
    p = dict(zip(PRIVILEGED_FIELDS, obs["privileged"], strict=True))
    assert math.degrees(p["roll_rad"]) > 10.0  # atan(0.12 / 0.54) = 12.5 deg, less the belts' give
    assert p["height_above_floor_m"] == pytest.approx(level["height_above_floor_m"], abs=0.03)
    assert p["rise_m"] == pytest.approx(-0.12)  # the obstacle ahead: the way down


def _rotation(axis: tuple[float, float, float], angle_deg: float, yaw_deg: float = 0.0) -> np.ndarray:
    """Rotation matrix: a heading of ``yaw_deg``, then ``angle_deg`` about the body ``axis``."""
    quat_yaw = np.array([math.cos(math.radians(yaw_deg) / 2), 0, 0, math.sin(math.radians(yaw_deg) / 2)])
    half = math.radians(angle_deg) / 2
    quat_body = np.array([math.cos(half), *(math.sin(half) * np.asarray(axis, float))])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, quat_yaw, quat_body)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, 45.0, -60.0, 90.0])
def test_flip_axis_follows_the_robots_own_axes(yaw_deg):
    for angle in (100.0, -100.0, 150.0):
        assert flip_axis(_rotation((1, 0, 0), angle, yaw_deg)) == "roll"
        assert flip_axis(_rotation((0, 1, 0), angle, yaw_deg)) == "pitch"
    # mostly roll with some pitch, and the other way round
    assert flip_axis(_rotation((1, 0.4, 0), 95.0, yaw_deg)) == "roll"
    assert flip_axis(_rotation((0.4, 1, 0), 95.0, yaw_deg)) == "pitch"
    # world axes blur at a heading: a roll-over at 90 deg of heading reads as over the nose or back
    if yaw_deg == 90.0:
        assert flip_direction(_rotation((1, 0, 0), 100.0, yaw_deg)) != "side"


def test_the_env_reports_the_flip_axis_and_eval_counts_it():
    env = gym.make(flipper_rl.TERRAIN_ENV_ID, terrain="side-step")
    base = env.unwrapped
    results = []
    for axis, want in (((1, 0, 0), "roll"), ((0, 1, 0), "pitch"), ((0, -1, 0), "pitch")):
        env.reset(seed=0)
        half = math.radians(120.0) / 2
        base.data.qpos[base.robot.root_qpos + 3: base.robot.root_qpos + 7] = [math.cos(half),
                                                                              *(math.sin(half) * np.array(axis))]
        base.data.qpos[base.robot.root_qpos + 2] += 0.5  # clear of the floor: it falls, still over
        mujoco.mj_forward(base.model, base.data)
        _, _, terminated, _, info = env.step(np.zeros(2, np.float32))
        assert terminated and info["flipped"] and info["flip_axis"] == want
        results.append(EpisodeResult(0, False, True, -1000.0, 1, terrain_kind="side-step", flip_axis=want))
    results.append(EpisodeResult(1, True, False, 100.0, 60, terrain_kind="side-step"))
    summary = summarize(results)
    assert (summary["flip_rate"], summary["roll_over_rate"], summary["pitch_over_rate"]) == (0.75, 0.25, 0.5)
    table = format_table(summary, "t")
    assert "roll-over rate" in table and "pitch-over rate" in table
    # off the stairs env (no terrain) the split is unknown, not zero
    assert summarize([EpisodeResult(0, False, True, -1.0, 1)])["roll_over_rate"] is None


def test_the_new_kinds_are_named_and_leave_the_mixtures_as_they_were():
    assert set(ASYMMETRIC_KINDS).isdisjoint(KINDS)  # multi and mixed draw from KINDS only
    for kind in ASYMMETRIC_KINDS:
        names = {n for n, e in TERRAINS.items() if e.kind == kind}
        assert names == {kind, f"{kind}-random", f"{kind}-train", f"{kind}-heldout"}
        assert env_id_for(f"{kind}-heldout") == flipper_rl.TERRAIN_ENV_ID


def test_eval_cli_runs_a_new_kind_and_adds_the_roll_and_pitch_keys():
    result = CliRunner().invoke(app, ["eval", "--terrain", "stairs-yaw-heldout", "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["terrain"] == "stairs-yaw-heldout" and summary["env"] == flipper_rl.TERRAIN_ENV_ID
    assert summary["roll_over_rate"] + summary["pitch_over_rate"] == summary["flip_rate"]

