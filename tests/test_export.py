"""ONNX export: every policy kind's graph agrees with torch (<= 1e-5) on random and episode observations,
its contract says what a robot must feed it, and a shipped controller exports."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import flipper_rl
from flipper_rl.export import export_policy_dir
from flipper_rl.export.parity import compare, onnx_outputs, random_inputs

KINDS = ("actor-2d", "actor-3d", "q", "recurrent")
ENV_KWARGS = {"proprioception": True}


@pytest.fixture(scope="module")
def exported(exported_small):
    return exported_small


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_matches_torch_on_random_observations(exported, kind):
    policy, model, contract = exported[kind]
    assert contract["export_check"]["max_abs_diff"] <= 1e-5
    assert compare(policy, model / "policy.onnx", random_inputs(policy, 200, seed=3)) <= 1e-5


def _episode_observations(steps: int = 30) -> list[dict]:
    from flipper_rl.control.reference import make_controller

    env = gym.make(flipper_rl.ENV_ID, **ENV_KWARGS)
    controller = make_controller("scripted", 0)
    controller.reset(0)
    obs, _ = env.reset(seed=0)
    out = []
    for _ in range(steps):
        out.append(obs)
        obs, *_ = env.step(controller.act(obs, env.unwrapped))
    env.close()
    return out


@pytest.mark.parametrize("kind", ("actor-2d", "actor-3d", "q"))
def test_the_graph_acts_as_the_torch_policy_on_episode_observations(exported, kind):
    """The graph's codec is the training one: its action equals the policy object's own call."""
    policy, model, _ = exported[kind]
    observations = _episode_observations()
    batch = {k.name: np.stack([o[k.name] for o in observations]) for k in policy.spec.keys}
    out = onnx_outputs(model / "policy.onnx", batch)
    if kind == "q":
        assert out["action_index"].tolist() == [policy(o) for o in observations]
    else:
        expected = np.stack([policy(o) for o in observations])
        assert np.max(np.abs(out["action"] - expected)) <= 1e-5
        np.testing.assert_allclose(out["command"], out["action"] * np.pi / 2, atol=1e-6)


def test_the_recurrent_graph_carries_its_state_like_the_policy(exported):
    policy, model, _ = exported["recurrent"]
    policy.reset()
    h = c = np.zeros((1, 16), np.float32)
    for obs in _episode_observations(12):
        feeds = {"front_depth": obs["front_depth"][-1:][None], "back_depth": obs["back_depth"][-1:][None],
                 "imu": obs["imu"][None], "proprio": obs["proprio"][None], "h_in": h, "c_in": c}
        out = onnx_outputs(model / "policy.onnx", feeds)
        h, c = out["h_out"], out["c_out"]
        assert np.max(np.abs(out["action"][0] - policy(obs))) <= 1e-5


def test_the_contract_says_units_timing_and_robot(exported):
    _, model, contract = exported["actor-2d"]
    on_disk = json.loads((model / "contract.json").read_text())
    assert on_disk["format"] == "flipper_rl.deploy/1" and on_disk["kind"] == "actor"
    depth = {i["name"]: i for i in on_disk["inputs"] if i["role"] == "depth"}
    cam = depth["front_depth"]["camera"]
    assert (cam["width_px"], cam["height_px"], cam["frames"], cam["frame_period_s"]) == (34, 34, 4, 0.25)
    assert cam["mount"]["looking"] == "forward" and depth["back_depth"]["camera"]["mount"]["x_m"] < 0
    imu = next(i for i in on_disk["inputs"] if i["role"] == "imu")
    assert [c["units"] for c in imu["components"]] == ["rad/s"] * 3 + ["m/s^2"] * 3
    comps = on_disk["outputs"][1]["components"]
    assert [c["units"] for c in comps] == ["rad", "rad"] and comps[0]["scale"] == pytest.approx(np.pi / 2)
    assert on_disk["robot"]["name"] == "b-free" and on_disk["robot"]["fingerprint"]
    recurrent = exported["recurrent"][2]
    assert recurrent["state"][0]["shape"] == [-1, 16]
    assert next(i for i in recurrent["inputs"] if i["role"] == "depth")["shape"] == [-1, 1, 34, 34]
    assert exported["q"][2]["discrete"]["step_rad"] == pytest.approx(np.radians(10))


def test_a_shipped_controller_exports_with_its_card(tmp_path):
    contract = export_policy_dir("pretrained-passenger", tmp_path, check_batch=16)
    assert contract["robot"]["name"] == "tracked-chair" and contract["passenger_kg_range"] == [40.0, 120.0]
    assert json.loads((tmp_path / "model_card.json").read_text())["name"] == "pretrained-passenger"
    assert contract["export_check"]["max_abs_diff"] <= 1e-5


def test_the_shipped_passenger_controller_exports_every_lever(tmp_path):
    contract = export_policy_dir("pretrained-carry", tmp_path, check_batch=16)
    assert contract["robot"]["name"] == "tracked-chair-cushion" and contract["passenger_kg_range"] == [40.0, 120.0]
    names = [c["name"] for c in contract["outputs"][1]["components"]]
    assert names == ["front_flipper_target", "rear_flipper_target", "seat_pitch_target", "belt_speed"]
    assert contract["env_id"] == "flipper_rl/PassengerChair-v0" and contract["export_check"]["max_abs_diff"] <= 1e-5


def test_an_unknown_policy_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError):
        export_policy_dir("pretrained-nonesuch", tmp_path)
