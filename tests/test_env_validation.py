"""Every keyword of FlipperStairsEnv is refused with a clear error, or accepted and really runs.

The property tests draw each keyword from values around its allowed range and from wild ones
(negative, 0, huge, NaN, infinity, wrong types, text). A value is either refused by the
constructor with a ValueError that names the keyword, or the env resets and steps with finite
observations, rewards and info numbers. Nothing in between: no value may fail only at reset,
deep inside MuJoCo, or with a message that does not say which keyword was wrong.
"""

from __future__ import annotations

import functools
import inspect
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.envs.flipper import RANDOM_TERRAINS, TERRAIN_NAMES, FlipperStairsEnv
from flipper_rl.envs.spec import KEYWORDS as ENV_KEYWORDS
from flipper_rl.sim.randomization import RANDOMIZATIONS
from flipper_rl.sim.rewards import VARIANTS
from flipper_rl.sim.sensors import DepthCameraSpec, ImuSpec
from flipper_rl.sim.terrain.base import LIMITS
from flipper_rl.sim.terrain.catalogue import TERRAINS
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec

STEPS = 2
"""Control steps run on every accepted configuration."""

# --- strategies ------------------------------------------------------------------------------

WILD = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.sampled_from([10**400, -(10**400), 2**63]),
    st.floats(),  # NaN, +-inf, huge, tiny, -0.0
    st.sampled_from([np.nan, np.inf, -np.inf, np.float32(np.nan), np.int64(-3), np.float64(0.0),
                     np.bool_(True), np.zeros(2), np.ones((2, 2)), object(), "standard", "", "nan"]),
    st.text(max_size=6), st.binary(max_size=3), st.lists(st.floats(), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
"""Values no keyword should accept (a few happen to be fine for one keyword or another)."""


def around(lo: float, hi: float) -> st.SearchStrategy:
    """Finite floats from a little below ``lo`` to a little above ``hi``, the limits included."""
    margin = (hi - lo) / 2 + 1.0
    return st.one_of(st.floats(lo - margin, hi + margin), st.sampled_from([lo, hi, 0.0, -0.0]))


def mix(valid: st.SearchStrategy, bad: st.SearchStrategy) -> st.SearchStrategy:
    """Half the draws from ``valid``, a quarter each from ``bad`` and from WILD."""
    # flatmap, not one_of: one_of would flatten WILD's many branches and drown the valid ones
    return st.sampled_from([valid, valid, bad, WILD]).flatmap(lambda strategy: strategy)


def num(lo: float, hi: float) -> st.SearchStrategy:
    """A number in ``[lo, hi]``, around it, or a wild value."""
    return mix(st.floats(lo, hi), around(lo, hi))


def pair(lo: float, hi: float, integer: bool = False) -> st.SearchStrategy:
    """A sorted (low, high) pair within ``[lo, hi]``, or a bad sequence."""
    elements = st.integers(int(lo), int(hi)) if integer else st.floats(lo, hi)
    good = st.lists(elements, min_size=2, max_size=2, unique=True).map(sorted).map(tuple)
    return mix(good, vector(2, lo, hi))


def vector(length: int, lo: float, hi: float) -> st.SearchStrategy:
    """Sequences of numbers around ``[lo, hi]`` and of wrong lengths: tuples, lists and arrays."""
    seqs = st.lists(st.one_of(around(lo, hi), st.floats()), min_size=max(length - 1, 0), max_size=length + 1)
    return st.one_of(seqs.map(tuple), seqs, seqs.map(np.array))


def good_vector(length: int, lo: float, hi: float) -> st.SearchStrategy:
    """``length`` numbers in ``[lo, hi]``, as a tuple, list or array."""
    good = st.lists(st.floats(lo, hi), min_size=length, max_size=length)
    return st.one_of(good.map(tuple), good, good.map(np.array))


@st.composite
def stair_specs(draw) -> StairSpec:
    """Valid flights anywhere in LIMITS, corners included."""
    kw = {name: draw(st.floats(lo, hi)) for name, (lo, hi) in LIMITS.items() if name != "num_steps"}
    kw["num_steps"] = draw(st.integers(*LIMITS["num_steps"]))
    kw["goal_distance_m"] = min(kw["goal_distance_m"], kw["landing_m"] - 0.2)
    kw["rise_m"] = min(kw["rise_m"], 0.8 * kw["tread_m"])  # under the 40 deg slope limit
    return StairSpec(**kw)


@st.composite
def distributions(draw) -> StairDistribution:
    """Valid random-terrain distributions."""
    rise = sorted(draw(st.lists(st.floats(*LIMITS["rise_m"]), min_size=2, max_size=2, unique=True)))
    tread = sorted(draw(st.lists(st.floats(*LIMITS["tread_m"]), min_size=2, max_size=2, unique=True)))
    steps = sorted(draw(st.lists(st.integers(*LIMITS["num_steps"]), min_size=2, max_size=2)))
    assume(rise[1] <= 0.8 * tread[0])  # under the 40 deg slope limit
    # Friction ratio * rise / tread must stay within LIMITS["friction"] at every corner.
    least, most = LIMITS["friction"][0] * tread[1] / rise[0], LIMITS["friction"][1] * tread[0] / rise[1]
    assume(least < most)
    ratio = sorted(draw(st.lists(st.floats(least, most), min_size=2, max_size=2, unique=True)))
    try:
        return StairDistribution(tuple(rise), tuple(tread), tuple(steps), tuple(ratio),
                                 draw(st.sampled_from(["all", "train", "heldout"])))
    except ValueError:  # a corner rounded past a limit
        assume(False)


camera_specs = st.builds(
    DepthCameraSpec, width_px=st.integers(1, 256), height_px=st.integers(1, 256),
    hfov_deg=st.floats(0.01, 179.99), vfov_deg=st.floats(0.01, 179.99),
    min_range_m=st.floats(0.01, 1.0), max_range_m=st.floats(1.5, 4.5),
)
imu_specs = st.builds(
    ImuSpec, gyro_noise_std_rad_s=st.floats(0, 10), accel_noise_std_mps2=st.floats(0, 10),
    gyro_range_rad_s=st.floats(10, 1e4), accel_range_mps2=st.floats(10, 1e4),
)

MAX_WEIGHT = 1e6
VALID: dict[str, st.SearchStrategy] = {
    "terrain": st.one_of(st.sampled_from(TERRAIN_NAMES), stair_specs(),
                         st.sampled_from([e.spec for e in TERRAINS.values() if e.spec is not None])),
    "distribution": st.one_of(st.none(), distributions()),
    "belt_speed_mps": st.floats(0.0, 1.0),
    "control_dt_s": st.integers(4, 800).map(lambda k: k * 0.0025),  # whole multiples of the default physics step
    "physics_dt_s": st.integers(25, 1000).map(lambda k: 0.25 / k),  # whole divisors of the default control step
    "imu_samples_per_step": st.integers(1, 100),
    "flip_tilt_deg": st.floats(30.0, 180.0),
    "start_x_jitter_m": st.floats(0.0, 0.1),
    "start_y_jitter_m": st.floats(0.0, 0.05),
    "start_yaw_jitter_deg": st.floats(0.0, 30.0),
    "gyro_weight": good_vector(3, 0.0, MAX_WEIGHT),
    "accel_weight": good_vector(2, 0.0, MAX_WEIGHT),
    "progress_weight": st.floats(0.0, MAX_WEIGHT),
    "stuck_penalty": st.floats(0.0, MAX_WEIGHT),
    "stuck_threshold_m": st.floats(0.0, 2.0),
    "flip_penalty": st.floats(0.0, MAX_WEIGHT),
    "goal_reward": st.floats(0.0, MAX_WEIGHT),
    "height_weight": st.floats(0.0, MAX_WEIGHT),
    "seat_accel_weight": st.floats(0.0, MAX_WEIGHT),
    "seat_jerk_weight": st.floats(0.0, MAX_WEIGHT),
    "seat_tilt_weight": st.floats(0.0, MAX_WEIGHT),
    "reward": st.sampled_from(VARIANTS),
    "imu": st.one_of(st.none(), imu_specs),
    "camera": st.one_of(st.none(), camera_specs),
    "proprioception": st.booleans(),
    "privileged": st.booleans(),
    "render_mode": st.sampled_from([None, "rgb_array", "depth_array"]),
    "render_width": st.integers(16, 4096),
    "render_height": st.integers(16, 4096),
    "robot": st.sampled_from(["b-free", "tracked-chair"]),
    # a map goes with a URDF robot only (tests/test_robot_import_direct.py): with a preset, none
    "robot_map": st.none(),
    "passenger_kg": st.one_of(st.none(), st.floats(0.1, 200.0)),
    "passenger_com_above_seat_m": st.one_of(st.none(), st.floats(0.0, 1.0)),
    # "seat" needs a robot whose seat pitches: tested on its own in test_robot_options.py
    "actions": st.sampled_from([("flippers",), ("flippers", "speed"), ["flippers", "speed"]]),
    "seat_levelling": st.booleans(),
    "steering": st.sampled_from(["none", "centre-line"]),
    "randomization": st.one_of(st.none(), st.sampled_from(
        [f"{name}{split}" for name in RANDOMIZATIONS for split in ("", ":all", ":train", ":heldout")])),
}
"""Values each keyword accepts (with the others at their defaults)."""

BAD: dict[str, st.SearchStrategy] = {
    "terrain": st.one_of(st.text(max_size=8), st.just(ImuSpec())),
    "distribution": st.just(StairSpec()),
    "control_dt_s": st.one_of(st.integers(1, 900).map(lambda k: k * 0.0025), around(0.01, 2.0)),
    "physics_dt_s": st.one_of(st.integers(1, 3000).map(lambda k: 0.25 / k), around(1e-4, 0.01)),
    "imu_samples_per_step": st.one_of(st.integers(-2, 120), around(0, 100)),
    "gyro_weight": vector(3, 0.0, MAX_WEIGHT),
    "accel_weight": vector(2, 0.0, MAX_WEIGHT),
    "reward": st.text(max_size=8),
    "camera": st.just(ImuSpec()),
    "proprioception": st.sampled_from([0, 1, "yes", np.bool_(False)]),
    "privileged": st.sampled_from([0, 1, "yes", None]),
    "render_mode": st.sampled_from(["human", "rgb", "RGB_ARRAY", "depth_array "]),
    "render_width": st.one_of(st.integers(-1, 5000), st.sampled_from([15, 4097, 640.0])),
    "render_height": st.one_of(st.integers(-1, 5000), st.sampled_from([15, 4097, 480.0])),
    "robot": st.sampled_from(["b_free", "B-FREE", "robot.toml", "missing.toml", "tracked-chair "]),
    "robot_map": st.sampled_from(["map.toml", "", "tests/data/fixture_tracker/fixture_tracker.map.toml", 1]),
    "passenger_com_above_seat_m": around(0.0, 1.0),
    "actions": st.sampled_from([(), ("seat",), ("flippers", "flippers"), ("speed", "flippers"), "flippers",
                                ("flippers", "seat"), ("flippers", "wheels")]),
    "seat_levelling": st.sampled_from([0, 1, "yes", None]),
    "steering": st.sampled_from(["", "Centre-line", "center-line", "left", None, 1]),
    "randomization": st.sampled_from(["", "full:", "full:test", "Full", "sensors:train:x", ":train"]),
}
"""Values near or past each keyword's limits; numbers default to a margin around the VALID range."""
for _name, _lo_hi in {"belt_speed_mps": (0, 1), "flip_tilt_deg": (30, 180), "start_x_jitter_m": (0, 0.1),
                      "start_y_jitter_m": (0, 0.05), "start_yaw_jitter_deg": (0, 30), "stuck_threshold_m": (0, 2),
                      **dict.fromkeys(("progress_weight", "stuck_penalty", "flip_penalty", "goal_reward",
                                       "height_weight", "seat_accel_weight", "seat_jerk_weight",
                                       "seat_tilt_weight"), (0, MAX_WEIGHT))}.items():
    BAD[_name] = around(*_lo_hi)
BAD["passenger_kg"] = around(0.1, 200.0)

KEYWORDS: dict[str, st.SearchStrategy] = {
    name: st.sampled_from([VALID[name], BAD.get(name, WILD), WILD]).flatmap(lambda strategy: strategy)
    for name in VALID
}
"""A strategy for every constructor keyword: a third each of valid, borderline and wild values."""

CONTEXT = {"distribution": {"terrain": "random"}}
"""Keywords that only take effect with another one set: ``distribution`` needs a random terrain."""


# --- the property ----------------------------------------------------------------------------

def _assert_finite(where: str, obs: dict, info: dict) -> None:
    for key, value in obs.items():
        assert np.all(np.isfinite(value)), f"{where}: obs[{key!r}] not finite"
    for key, value in info.items():
        if isinstance(value, (int, float, np.number, np.ndarray)) and not isinstance(value, (bool, np.bool_)):
            assert np.all(np.isfinite(value)), f"{where}: info[{key!r}]={value!r} not finite"


def refused_or_runs(kwargs: dict, names) -> bool:
    """Build the env from ``kwargs``: a refusal must name one of ``names``; else it must run.

    Returns:
        Whether the configuration was accepted.
    """
    try:
        env = FlipperStairsEnv(**kwargs)
    except ValueError as exc:
        message = str(exc)
        assert any(name in message for name in names), f"{message!r} names none of {names}"
        assert "\n" not in message, "one line"
        event("refused")
        return False
    event("accepted")
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=0)
    _assert_finite("reset", obs, info)
    assert env.observation_space.contains(obs)
    for i in range(STEPS):
        obs, reward, terminated, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        assert math.isfinite(reward), f"step {i}: reward {reward}"
        _assert_finite(f"step {i}", obs, info)
        assert env.observation_space.contains(obs), f"step {i}: obs outside the observation space"
        if terminated:
            obs, info = env.reset(seed=1)
    if env.render_mode == "depth_array":
        assert np.all(np.isfinite(env.render()))
    env.close()
    return True


def test_every_keyword_has_a_strategy():
    """A new env keyword (a field of a part, or the constructor's ``render_mode``) must come with its
    strategy (and so with its validation)."""
    params = [p for p in inspect.signature(FlipperStairsEnv.__init__).parameters
              if p not in ("self", "env_spec", "keywords")]
    assert sorted(KEYWORDS) == sorted([*params, *ENV_KEYWORDS])


@pytest.mark.parametrize("name", list(KEYWORDS))
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_each_keyword_is_refused_by_name_or_runs(name, data):
    value = data.draw(KEYWORDS[name], label=name)
    refused_or_runs({**CONTEXT.get(name, {}), name: value}, [name])


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_keywords_together_are_refused_by_name_or_run(data):
    names = data.draw(st.lists(st.sampled_from(list(KEYWORDS)), min_size=2, max_size=8, unique=True), label="names")
    kwargs = {name: data.draw(KEYWORDS[name], label=name) for name in names}
    refused_or_runs(kwargs, names)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_valid_keywords_together_run(data):
    """Values valid alone, combined: only the control/physics/IMU step counts constrain each other (and the
    comfort reward the physics step: it samples the seat at 250 Hz or faster)."""
    names = data.draw(st.lists(st.sampled_from(list(VALID)), min_size=3, max_size=12, unique=True), label="names")
    kwargs = {key: value for name in names for key, value in CONTEXT.get(name, {}).items()}
    kwargs.update({name: data.draw(VALID[name], label=name) for name in names})
    # The step counts constrain each other, and a randomised action delay must stay below the control step.
    coupled = {"control_dt_s", "physics_dt_s", "imu_samples_per_step", "randomization"}
    accepted = refused_or_runs(kwargs, names)
    comfort_too_coarse = kwargs.get("reward") == "comfort" and kwargs.get("physics_dt_s", 0.0025) > 1 / 250
    # A distribution with a drawn terrain that is not a random flight up is refused by name too.
    misplaced = kwargs.get("distribution") is not None and kwargs.get("terrain", "standard") not in RANDOM_TERRAINS
    assert accepted or misplaced or comfort_too_coarse or len(coupled & set(names)) >= 2, (
        "only coupled step counts may refuse a valid mix")
    if comfort_too_coarse:
        assert not accepted, "the comfort reward must refuse a physics step too long for the seat's weightings"


# --- the spec dataclasses the env takes ------------------------------------------------------

CAMERA_FIELDS = {
    "width_px": mix(st.integers(1, 256), st.integers(-1, 300)),
    "height_px": mix(st.integers(1, 256), st.integers(-1, 300)),
    "hfov_deg": num(0.01, 179.99), "vfov_deg": num(0.01, 179.99),
    "min_range_m": num(0.01, 1.0), "max_range_m": num(1.5, 4.5),
}
IMU_FIELDS = {
    "gyro_noise_std_rad_s": num(0.0, 10.0), "accel_noise_std_mps2": num(0.0, 10.0),
    "gyro_range_rad_s": num(10.0, 1e4), "accel_range_mps2": num(10.0, 1e4),
}


@pytest.mark.parametrize("spec_cls, fields, keyword", [
    (DepthCameraSpec, CAMERA_FIELDS, "camera"), (ImuSpec, IMU_FIELDS, "imu"),
])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_sensor_specs_are_refused_by_field_or_run(spec_cls, fields, keyword, data):
    names = data.draw(st.lists(st.sampled_from(list(fields)), min_size=1, max_size=3, unique=True), label="fields")
    kw = {name: data.draw(fields[name], label=name) for name in names}
    try:
        spec = spec_cls(**kw)
    except ValueError as exc:
        assert any(name in str(exc) for name in names), f"{exc} names none of {names}"
        return
    assert refused_or_runs({keyword: spec}, [keyword])


RANGE_FIELDS = {
    # Valid pairs mostly give valid flights (slope <= 40 deg, friction within LIMITS); bad ones go past LIMITS.
    "rise_m": pair(0.08, 0.2), "tread_m": pair(0.25, 0.6), "num_steps": pair(1, 20, integer=True),
    "friction_ratio": pair(0.4, 2.4), "split": mix(st.sampled_from(["all", "train", "heldout"]), st.text(max_size=8)),
}


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_distribution_is_refused_by_field_or_draws_valid_flights(data):
    """An accepted StairDistribution never draws a flight that StairSpec refuses."""
    names = data.draw(st.lists(st.sampled_from(list(RANGE_FIELDS)), min_size=1, max_size=5, unique=True))
    kw = {name: data.draw(RANGE_FIELDS[name], label=name) for name in names}
    try:
        dist = StairDistribution(**kw)
    except ValueError as exc:
        assert any(name in str(exc) for name in names), f"{exc} names none of {names}"
        event("refused")
        return
    event("accepted")
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert isinstance(dist.sample(rng), StairSpec)  # StairSpec validates in __post_init__
    for lo_hi in (dist.rise_m, dist.tread_m, dist.friction_ratio):  # the corners sample() can reach
        assert lo_hi[0] < lo_hi[1]


def test_stair_spec_fields_are_stored_as_plain_numbers():
    spec = StairSpec(num_steps=np.int64(4), rise_m=np.float32(0.15), tread_m=6 * 0.05)
    assert type(spec.num_steps) is int and type(spec.rise_m) is float
    assert StairSpec(num_steps=4.0).num_steps == 4 and isinstance(StairSpec(num_steps=4.0).num_steps, int)


# --- regressions: the reported reproductions -------------------------------------------------

@pytest.mark.parametrize("kwargs, name", [
    ({"terrain": None}, "terrain"),  # was KeyError: None at reset
    ({"terrain": ["standard"]}, "terrain"),  # was TypeError: unhashable type
    ({"start_x_jitter_m": -1}, "start_x_jitter_m"),  # failed only at reset, in numpy
    ({"start_x_jitter_m": float("nan")}, "start_x_jitter_m"),
    ({"start_y_jitter_m": float("inf")}, "start_y_jitter_m"),
    ({"start_yaw_jitter_deg": -3.0}, "start_yaw_jitter_deg"),
    ({"render_width": 0}, "render_width"),  # rendered an empty image
    ({"render_height": 480.5}, "render_height"),
    ({"gyro_weight": 5}, "gyro_weight"),  # was TypeError from tuple(5)
    ({"camera": DepthCameraSpec}, "camera"),  # the class, not an instance
    ({"proprioception": "no"}, "proprioception"),  # bool("no") is True
    ({"physics_dt_s": 1e-4, "control_dt_s": 2.0}, "physics_dt_s"),  # 20000 physics steps a step
    ({"physics_dt_s": 0.01, "reward": "comfort"}, "physics_dt_s"),  # was a ValueError of the filters at reset
])
def test_reported_bad_values_fail_in_make_naming_the_keyword(kwargs, name):
    with pytest.raises(ValueError, match=name) as exc:
        gym.make(flipper_rl.ENV_ID, **kwargs)
    assert repr(kwargs[name])[:20] in str(exc.value), "the message repeats the bad value"
    assert "allowed" in str(exc.value)


def test_defaults_sit_inside_the_ranges():
    """The jitter bounds equal the defaults at the narrowest flight; the defaults must still pass."""
    env = FlipperStairsEnv(start_x_jitter_m=0.1, start_y_jitter_m=0.05, start_yaw_jitter_deg=30.0)
    assert env.start_jitter[:2] == (0.1, 0.05)
    with pytest.raises(ValueError, match="start_y_jitter_m"):
        FlipperStairsEnv(start_y_jitter_m=float(np.nextafter(0.05, 1.0)))


def test_negative_zero_jitter_runs():
    """-0.0 passes ">= 0" but numpy's uniform(0.0, -0.0) refuses it: it must reach reset as 0.0."""
    env = FlipperStairsEnv(start_x_jitter_m=-0.0, start_y_jitter_m=-0.0, start_yaw_jitter_deg=-0.0)
    env.reset(seed=0)
    assert all(math.copysign(1.0, j) == 1.0 for j in env.start_jitter)


@pytest.mark.parametrize("options, message", [
    ({"stairs": StairSpec(), "seed": 3}, "unknown keys 'seed'; allowed: 'terrain', 'stairs'"),
    ({"stairs": StairSpec(), "terrain": StairSpec()}, "both 'terrain' and 'stairs'"),
    ({"terrain": "standard"}, "StairSpec or a CourseSpec"),
    ({"flight": StairSpec()}, "'flight'"),
    ({"stairs": "standard"}, "StairSpec"),
    (["stairs"], "options"),
])
def test_bad_reset_options_are_refused(options, message):
    env = FlipperStairsEnv()
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


def test_reset_options_that_are_allowed():
    env = FlipperStairsEnv()
    for options in (None, {}, {"stairs": None}):
        env.reset(seed=0, options=options)
    _, info = env.reset(seed=0, options={"stairs": StairSpec(num_steps=2)})
    assert info["stairs"].num_steps == 2


@functools.cache
def _gl_error() -> str | None:
    try:
        env = FlipperStairsEnv(render_mode="rgb_array", render_width=16, render_height=16)
        env.reset(seed=0)
        env.render()
        env.close()
    except Exception as exc:  # pragma: no cover - depends on the machine's OpenGL
        return str(exc)
    return None


@pytest.mark.parametrize("width, height", [(16, 16), (1000, 300), (4096, 32), (32, 4096)])
def test_chase_images_of_any_accepted_size_render(width, height):
    """Sizes past the scene's 640 x 480 offscreen buffer used to fail at the first render."""
    if _gl_error():
        pytest.skip(f"no OpenGL context: {_gl_error()}")
    env = FlipperStairsEnv(render_mode="rgb_array", render_width=width, render_height=height)
    env.reset(seed=0)
    img = env.render()
    env.close()
    assert img.shape == (height, width, 3) and img.std() > 1


def test_an_episode_at_a_coarse_physics_step_is_evaluated_without_comfort_figures():
    """Below 250 Hz the seat's weightings are undefined: eval reports no comfort figures, and runs."""
    from flipper_rl.control.evaluation import run_episode
    from flipper_rl.control.reference import ScriptedController

    env = gym.make(flipper_rl.ENV_ID, physics_dt_s=0.01, max_episode_steps=3)
    result = run_episode(env, ScriptedController(), seed=0)
    assert result.comfort_av_mps2 is None and result.comfort_vdv_z_mps175 is None
    env.close()


@settings(max_examples=50, deadline=None)
@given(needs=st.dictionaries(st.sampled_from(["actions", "robot", "proprioception"]),
                             st.sampled_from([True, "b-free", ("flippers", "speed"), ["flippers"]]), max_size=3),
       given_kwargs=st.dictionaries(st.sampled_from(["actions", "robot", "terrain"]),
                                    st.sampled_from([True, "b-free", ["flippers", "speed"], ("flippers",)]),
                                    max_size=3))
def test_with_needs_merges_agreeing_keywords_and_names_each_clash(needs, given_kwargs):
    from flipper_rl.validation import with_needs

    def plain(v):
        return list(v) if isinstance(v, tuple | list) else v

    clash = sorted(k for k in set(needs) & set(given_kwargs) if plain(needs[k]) != plain(given_kwargs[k]))
    if clash:
        with pytest.raises(ValueError) as err:
            with_needs(needs, given_kwargs, "cell 'x'")
        assert str(err.value).startswith("cell 'x' sets ") and all(f"{k}=" in str(err.value) for k in clash)
        return
    merged = with_needs(needs, given_kwargs)
    assert set(merged) == set(needs) | set(given_kwargs)
    assert all(plain(merged[k]) == plain(v) for d in (needs, given_kwargs) for k, v in d.items())
