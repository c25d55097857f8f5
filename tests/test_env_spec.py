"""The env from parts: the keyword table, the spec's JSON form, and the same env however it is described."""

from __future__ import annotations

import dataclasses
import inspect
import json

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.envs.flipper import FlipperStairsEnv
from flipper_rl.envs.parts import ActionsPart, ChairPart, EpisodePart, SensorsPart, TimingPart
from flipper_rl.envs.spec import KEYWORDS, PARTS, FlipperEnvSpec
from flipper_rl.sim.randomization import randomization
from flipper_rl.sim.rewards import RewardWeights
from flipper_rl.sim.sensors import DepthCameraSpec, ImuSpec
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec


def test_the_constructor_takes_at_most_ten_parameters():
    params = [p for p in inspect.signature(FlipperStairsEnv.__init__).parameters if p != "self"]
    assert len(params) <= 10, params


def test_every_part_field_is_one_keyword():
    fields = [(part, f.name) for part, cls in PARTS.items() for f in dataclasses.fields(cls) if f.init]
    assert sorted(KEYWORDS.values()) == sorted(fields)
    assert KEYWORDS["reward"] == ("reward", "variant")


def test_an_unknown_keyword_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="'belt_speed'.*allowed: .*belt_speed_mps"):
        FlipperStairsEnv(belt_speed=0.3)
    with pytest.raises(ValueError, match="env_spec"):
        FlipperStairsEnv(env_spec={"timing": {}})


def test_a_bad_value_in_a_part_names_its_keyword():
    with pytest.raises(ValueError, match="belt_speed_mps=2"):
        ActionsPart(belt_speed_mps=2)
    with pytest.raises(ValueError, match="control_dt_s=0.25 must be a whole multiple of physics_dt_s=0.003"):
        TimingPart(physics_dt_s=0.003)
    with pytest.raises(ValueError, match="reward='comfort'"):  # two parts that disagree
        FlipperEnvSpec(reward=RewardWeights(variant="comfort"), timing=TimingPart(physics_dt_s=0.005,
                                                                                  control_dt_s=0.25))
    with pytest.raises(ValueError, match="seat is fixed"):
        FlipperEnvSpec(actions=ActionsPart(actions=("flippers", "seat")))  # b-free's seat does not pitch


def test_keywords_replace_the_spec_fields_and_keep_the_rest():
    spec = FlipperEnvSpec(chair=ChairPart(robot="tracked-chair", passenger_kg=80.0))
    env = FlipperStairsEnv(spec, belt_speed_mps=0.3, passenger_kg=100.0)
    assert env.env_spec.chair.robot == "tracked-chair"
    assert env.env_spec.chair.passenger_kg == 100.0
    assert env.belt_speed_mps == 0.3
    assert env.env_spec.to_keywords() == {"robot": "tracked-chair", "passenger_kg": 100.0, "belt_speed_mps": 0.3}


def _episode(env: gym.Env, seed: int) -> list[float]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [float(obs["imu"].sum())]
    for _ in range(6):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out += [reward, float(obs["front_depth"].sum()), float(obs["imu"].sum())]
        if terminated or truncated:
            break
    return out


def test_a_spec_and_its_keywords_give_the_same_episode():
    keywords = dict(terrain="heldout", robot="tracked-chair", passenger_kg=90.0, actions=("flippers", "speed"),
                    randomization="full:heldout", proprioception=True, start_yaw_jitter_deg=5.0)
    spec = FlipperEnvSpec.from_keywords(**keywords)
    by_keywords = gym.make(flipper_rl.ENV_ID, **keywords)
    by_spec = gym.make(flipper_rl.ENV_ID, env_spec=spec)
    from_json = gym.make(flipper_rl.ENV_ID, env_spec=FlipperEnvSpec.from_json(json.loads(json.dumps(spec.to_json()))))
    first = _episode(by_keywords, seed=4)
    assert _episode(by_spec, seed=4) == first
    assert _episode(from_json, seed=4) == first


VALUES = st.fixed_dictionaries({}, optional={
    "terrain": st.sampled_from(["standard", "heldout", "stairs-down", "mixed", StairSpec(rise_m=0.15)]),
    "distribution": st.just(StairDistribution(rise_m=(0.13, 0.18))),
    "robot": st.sampled_from(["b-free", "tracked-chair"]),
    "passenger_kg": st.floats(0.1, 200.0),
    "actions": st.sampled_from([("flippers",), ("flippers", "speed")]),
    "belt_speed_mps": st.floats(0.0, 1.0),
    "imu": st.just(ImuSpec(gyro_noise_std_rad_s=0.02)),
    "camera": st.just(DepthCameraSpec(width_px=20)),
    "privileged": st.booleans(),
    "gyro_weight": st.tuples(*[st.floats(0, 10)] * 3),
    "reward": st.sampled_from(["paper", "shaped"]),
    "control_dt_s": st.sampled_from([0.25, 0.5]),
    "flip_tilt_deg": st.floats(30.0, 180.0),
    "start_yaw_jitter_deg": st.floats(0.0, 30.0),
    "randomization": st.sampled_from([None, "full", "sensors:heldout", randomization("full", "train")]),
    "render_width": st.integers(16, 4096),
})


@settings(max_examples=60, deadline=None)
@given(keywords=VALUES)
def test_the_json_form_and_the_keywords_round_trip(keywords):
    if keywords.get("distribution") is not None:
        keywords["terrain"] = "random"  # a distribution belongs to the random flights up
    spec = FlipperEnvSpec.from_keywords(**keywords)
    assert FlipperEnvSpec.from_json(json.loads(json.dumps(spec.to_json()))) == spec
    assert FlipperEnvSpec.from_keywords(**spec.to_keywords()) == spec
    # only what differs from the defaults is a keyword: a stored config holds no more than it did
    assert set(spec.to_keywords()) <= set(keywords)


def test_json_errors_name_the_part_and_field():
    with pytest.raises(ValueError, match="part 'timming'"):
        FlipperEnvSpec.from_json({"timming": {}})
    with pytest.raises(ValueError, match="unknown field.*'dt'"):
        FlipperEnvSpec.from_json({"timing": {"dt": 0.1}})
    with pytest.raises(ValueError, match="must carry a \"type\""):
        FlipperEnvSpec.from_json({"terrain": {"terrain": {"rise_m": 0.1}}})
    with pytest.raises(ValueError, match="flip_tilt_deg=10"):
        FlipperEnvSpec.from_json({"episode": {"flip_tilt_deg": 10}})


def test_parts_are_frozen_and_their_defaults_are_the_envs():
    spec = FlipperEnvSpec()
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.timing.control_dt_s = 0.1
    env = FlipperStairsEnv()
    assert (env.control_dt_s, env.physics_dt_s, env.n_substeps) == (0.25, 0.0025, 100)
    assert env.start_jitter == EpisodePart().start_jitter
    assert SensorsPart().camera_spec == DepthCameraSpec()
    assert spec.to_keywords() == {}


def test_the_passenger_chair_env_carries_a_drawn_person_on_flights_and_courses():
    env = gym.make(flipper_rl.PASSENGER_ENV_ID)
    spec = env.unwrapped.env_spec
    assert spec.chair.robot == "tracked-chair-cushion" and spec.layout.groups == ("flippers", "seat", "speed")
    assert env.action_space.shape == (4,) and spec.timing.physics_dt_s == 0.00125
    kinds, masses = set(), []
    for seed in range(12):
        _, info = env.reset(seed=seed)
        kinds.add(info["terrain_kind"])
        masses.append(info["perturbation"].passenger_kg)
    assert kinds == {"stairs-up", "stairs-down", "mixed"}
    assert all(40.0 <= m <= 120.0 for m in masses) and len(set(masses)) == 12
    # a matrix cell's passenger is that cell's
    _, info = gym.make(flipper_rl.PASSENGER_ENV_ID, passenger_kg=120.0).reset(seed=0)
    assert info["perturbation"].passenger_kg == 120.0


def test_a_policy_trained_on_an_env_id_that_names_its_robot_is_checked_against_that_robot():
    """A run on PassengerChair-v0 names no robot in its env_kwargs: the registered one is its robot."""
    from types import SimpleNamespace

    from flipper_rl.agents.policies.load import trained_robot

    assert trained_robot(SimpleNamespace(env_kwargs={}, env_id=flipper_rl.PASSENGER_ENV_ID)) == "tracked-chair-cushion"
    assert trained_robot(SimpleNamespace(env_kwargs={}, env_id=flipper_rl.ENV_ID)) == "b-free"
    assert trained_robot(SimpleNamespace(env_kwargs={"robot": "tracked-chair"}, env_id="")) == "tracked-chair"
