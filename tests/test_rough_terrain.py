"""Rough heightfield patches: the seeded field, its ranges and split halves, the compiled hfield against ray
casts, left against right, the cameras, the env and the scripted controller on it, mixed courses with one."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_course import surface_by_ray  # the ray cast down to the terrain, shared

import flipper_rl
from flipper_rl.control.evaluation import run_episode
from flipper_rl.control.reference import ScriptedController
from flipper_rl.envs.flipper import FlipperStairsEnv
from flipper_rl.sim.privileged import PRIVILEGED_FIELDS
from flipper_rl.sim.scene import build_model, scene_xml
from flipper_rl.sim.terrain.catalogue import MIXED_ROUGH_PRESET, TERRAINS, random_mixed, random_mixed_rough
from flipper_rl.sim.terrain.rough import GRID_STEP_M, TAPER_M, RoughCourse, random_rough, rough_field
from flipper_rl.sim.terrain.sections import Flat, Flight
from flipper_rl.sim.terrain.stairs import StairSpec

# The documented ranges, re-derived here: 4 equal cells per axis, train = odd sums of the cell indices.
GRID = {"amplitude_m": (0.05, 0.40), "wavelength_m": (0.3, 1.2), "friction": (0.6, 1.0)}


def _cell(s: RoughCourse) -> tuple[int, ...]:
    out = []
    for value, (lo, hi) in zip((s.amplitude_m, s.wavelength_m, s.friction), GRID.values(), strict=True):
        assert lo <= value <= hi, (value, lo, hi)
        out.append(min(int(np.searchsorted(np.linspace(lo, hi, 5), value, side="right")) - 1, 3))
    return tuple(out)


def _points(spec: RoughCourse, n: int, seed: int = 0) -> list[tuple[float, float]]:
    """``n`` (x, y) points over the patch and a little beyond its ends, within the course's width."""
    (x0, x1), half = _patch_x(spec), spec.width_m / 2
    rng = np.random.default_rng(seed)
    return [(float(rng.uniform(x0 - 0.2, x1 + 0.2)), float(rng.uniform(-half + 0.01, half - 0.01))) for _ in range(n)]


def _patch_x(spec: RoughCourse) -> tuple[float, float]:
    patch = next(f for f in spec.features() if f.num_steps == 0 and f.slope_rad == 0.0)
    return patch.x_start, patch.x_end


# --- the field -----------------------------------------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), amplitude=st.floats(0.01, 0.5), wavelength=st.floats(0.25, 3.0),
       length=st.floats(0.8, 6.0), width=st.floats(0.91, 4.0))
def test_the_field_is_seeded_within_its_amplitude_and_eased_to_its_edges(seed, amplitude, wavelength, length, width):
    h = rough_field(length, width, amplitude, wavelength, seed)
    assert np.array_equal(h, rough_field(length, width, amplitude, wavelength, seed))  # the same seed, bit for bit
    rows, cols = h.shape
    assert (cols - 1) * GRID_STEP_M >= length - 1e-9 and (rows - 1) * GRID_STEP_M >= width - 1e-9
    assert h.min() >= 0.0 and h.max() == pytest.approx(amplitude)
    assert not h[0].any() and not h[-1].any() and not h[:, 0].any() and not h[:, -1].any()


def test_different_seeds_give_different_fields_and_the_left_is_not_the_right():
    a, b = RoughCourse(field_seed=1), RoughCourse(field_seed=2)
    assert a != b and not np.allclose(a.heights, b.heights)
    assert np.array_equal(a.heights, RoughCourse(field_seed=1).heights)
    (x0, x1), spec = _patch_x(a), a
    xs = np.linspace(x0 + TAPER_M, x1 - TAPER_M, 60)
    # under the two tracks (b-free's are 0.3 m either side of the centre line): independent bumps
    left = np.array([spec.floor_height(x, 0.3) for x in xs])
    right = np.array([spec.floor_height(x, -0.3) for x in xs])
    assert np.abs(left - right).mean() > 0.1 * spec.amplitude_m
    assert np.abs(left - right).max() > 0.3 * spec.amplitude_m


# --- the catalogue's draws -----------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), split=st.sampled_from(["all", "train", "heldout"]))
def test_every_draw_is_seeded_in_range_and_of_its_split(seed, split):
    a, b = random_rough(np.random.default_rng(seed), split), random_rough(np.random.default_rng(seed), split)
    assert a == b and a.kind == "rough" and np.array_equal(a.heights, b.heights)
    parity = sum(_cell(a)) % 2  # _cell asserts every value within its documented range
    if split != "all":
        assert parity == (1 if split == "train" else 0)
    assert 0.0 <= a.heights.min() and a.heights.max() == pytest.approx(a.amplitude_m)


def test_train_and_heldout_are_complementary_halves():
    rng = np.random.default_rng(0)
    cells = {split: {_cell(random_rough(rng, split)) for _ in range(1200)} for split in ("train", "heldout")}
    assert not cells["train"] & cells["heldout"] and len(cells["train"]) == len(cells["heldout"]) == 32
    assert {sum(_cell(random_rough(rng))) % 2 for _ in range(100)} == {0, 1}
    assert len({random_rough(rng, "heldout").field_seed for _ in range(20)}) == 20  # a field of its own each
    with pytest.raises(ValueError, match="split"):
        random_rough(rng, "test")


def test_a_mixed_rough_course_is_a_mixed_course_with_a_patch_and_mixed_is_as_it_was():
    for seed in range(6):
        course = random_mixed_rough(np.random.default_rng(seed), "heldout")
        plain = random_mixed(np.random.default_rng(seed), "heldout")  # the same draws come first
        i = course.rough_section
        assert course.kind == "mixed-rough" and isinstance(course.sections[i - 1], Flat)
        assert course.sections[:i] + course.sections[i + 2:] == plain.sections
        assert course.sections[i] == Flat(2.0) and course.sections[i + 1] == Flat(0.6)
        assert course.friction >= plain.friction and course.goal_distance_m == plain.goal_distance_m
        assert GRID["amplitude_m"][0] <= course.amplitude_m <= GRID["amplitude_m"][1]
        assert GRID["wavelength_m"][0] <= course.wavelength_m <= GRID["wavelength_m"][1]
    assert TERRAINS["mixed-heldout"].draw is random_mixed  # the mixed names draw what they drew
    assert TERRAINS["mixed-rough-heldout"].draw is random_mixed_rough


@pytest.mark.parametrize("kwargs, field", [
    (dict(amplitude_m=0.0), "amplitude_m"), (dict(amplitude_m=0.6), "amplitude_m"),
    (dict(wavelength_m=0.1), "wavelength_m"), (dict(wavelength_m=float("nan")), "wavelength_m"),
    (dict(field_seed=-1), "field_seed"), (dict(field_seed=1.5), "field_seed"), (dict(field_seed=2**32), "field_seed"),
    (dict(rough_section=0), "rough_section"), (dict(rough_section=2), "rough_section"),
    (dict(sections=(Flat(0.6), Flat(0.5), Flat(1.5))), "rough_section=1 is a Flat of 0.5 m"),
    (dict(sections=(Flat(0.6), Flight(), Flat(1.5))), "rough_section=1 is a Flight"),
])
def test_bad_fields_are_refused_by_name(kwargs, field):
    with pytest.raises(ValueError, match=field) as err:
        RoughCourse(**kwargs)
    assert "\n" not in str(err.value) and "allowed" in str(err.value)


# --- the compiled heightfield ---------------------------------------------------------------------

@pytest.mark.parametrize("spec", [RoughCourse(), RoughCourse(amplitude_m=0.4, wavelength_m=0.3, field_seed=9),
                                  MIXED_ROUGH_PRESET], ids=["rough", "steep", "mixed-rough"])
def test_the_compiled_hfield_is_the_surface_floor_height_describes(spec):
    model = build_model(spec)
    assert model.nhfield == 1
    for x, y in _points(spec, 40):
        assert surface_by_ray(model, x, y) == pytest.approx(spec.floor_height(x, y), abs=1e-4), (x, y)
    # at the grid's points the surface is the generated height itself, above the flat the patch lies on
    (x0, x1), half = _patch_x(spec), spec.width_m / 2
    rows, cols = spec.heights.shape
    base = spec.floor_height(x0 - 0.01)
    for r, c in ((rows // 2, cols // 2), (rows // 3, 2 * cols // 3), (3 * rows // 4, cols // 4)):
        x, y = x0 + c * (x1 - x0) / (cols - 1), -half + r * spec.width_m / (rows - 1)
        assert surface_by_ray(model, x, y) == pytest.approx(base + spec.heights[r, c], abs=1e-4), (r, c)
    assert surface_by_ray(model, spec.goal_x) == pytest.approx(spec.goal_height_m, abs=1e-4)  # the goal's flat


def test_other_terrains_scenes_have_no_hfield():
    assert "hfield" not in scene_xml(StairSpec(), 0.002) and "hfield" not in scene_xml(TERRAINS["mixed"].spec, 0.002)


# --- the env, the cameras, the controllers --------------------------------------------------------

def test_the_env_resets_and_steps_on_it_and_the_privileged_state_reads_the_patch():
    env = FlipperStairsEnv(terrain="rough-heldout", privileged=True)
    obs, _ = env.reset(seed=5)
    spec = env.stairs
    assert isinstance(spec, RoughCourse) and spec.kind == "rough"
    p = dict(zip(PRIVILEGED_FIELDS, obs["privileged"], strict=True))
    # the patch is the obstacle ahead: its rise is the bumps' amplitude, its tread their wavelength
    assert p["rise_m"] == pytest.approx(spec.amplitude_m) and p["tread_m"] == pytest.approx(spec.wavelength_m)
    assert p["num_steps"] == 0 and p["friction"] == pytest.approx(spec.friction)
    controller = ScriptedController()
    x0, x1 = _patch_x(spec)
    while env.robot.position[0] < (x0 + x1) / 2:
        obs, _, terminated, truncated, _ = env.step(controller.act(obs, env))
        assert not (terminated or truncated)
    p = dict(zip(PRIVILEGED_FIELDS, obs["privileged"], strict=True))
    x, y, z = env.robot.position
    assert p["height_above_floor_m"] == pytest.approx(z - spec.floor_height(float(x), float(y)), abs=1e-5)
    assert 0.0 < p["height_above_floor_m"] < 0.3
    assert not any(w.number for w in env.data.warning)


def test_the_depth_cameras_see_the_bumps():
    """Two seconds in, on the patch's approach: on level ground the front image is its own mirror image,
    on the rough patch it is not (the bumps under the left track are not those under the right), and most
    of its rays end on the heightfield."""
    def seen(terrain) -> tuple[float, int]:
        env = FlipperStairsEnv(terrain=terrain, start_x_jitter_m=0.0, start_y_jitter_m=0.0, start_yaw_jitter_deg=0.0)
        obs, _ = env.reset(seed=0)
        for _ in range(8):
            obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
        depth = obs["front_depth"][-1]
        rough = env.model.geom("rough").id if isinstance(env.stairs, RoughCourse) else -2
        return float(np.abs(depth - depth[:, ::-1]).mean()), int((env.front_cam._geomid == rough).sum())

    assert seen("curb-up") == (0.0, 0)
    asymmetry, on_patch = seen(RoughCourse(amplitude_m=0.2))
    assert asymmetry > 0.02 and on_patch > 0.5 * 34 * 34


def test_the_scripted_controller_crosses_the_presets_and_a_held_out_patch():
    for terrain, seed in (("rough", 3), ("rough-heldout", 11), ("mixed-rough", 3)):
        env = gym.make(flipper_rl.TERRAIN_ENV_ID, terrain=terrain)
        result = run_episode(env, ScriptedController(), seed=seed)
        assert result.success and not result.flipped, terrain
        assert result.terrain_kind == TERRAINS[terrain].kind
        assert not any(w.number for w in env.unwrapped.data.warning)


def test_the_scripted_controller_has_no_crest_at_the_end_of_a_level_feature():
    """At the end of a climb the front flippers point down onto the landing; at the end of a rough patch
    (level: slope 0) they stay flat, since there is no edge to tip over."""
    controller = ScriptedController()
    patch = RoughCourse().features()[0]
    (flight,) = StairSpec().features()
    for f, crest in ((patch, False), (flight, True)):
        front, _ = controller._up(f, 0.0, f.x_end + 0.1, f.x_end - 0.8)
        assert (front == pytest.approx(-math.radians(controller.crest_deg))) is crest and (front == 0.0) is not crest
