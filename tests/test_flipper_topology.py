"""Flipper topologies (issue 32): two pairs (the default, unchanged) or four independent flippers, declared by
the robot description and followed by the MJCF, the action layout, proprioception, the privileged state, the
scripted controller, the export contract and the deploy runtime."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.control.reference import ScriptedController
from flipper_rl.sim.flipper_topology import TOPOLOGIES
from flipper_rl.sim.privileged import PRIVILEGED_FIELDS, privileged_fields
from flipper_rl.sim.robot_description import load_robot, robot_presets
from flipper_rl.sim.robot_mjcf import robot_mjcf
from flipper_rl.sim.robot_text import differences, to_toml

FOUR = ("front_left_flipper", "front_right_flipper", "rear_left_flipper", "rear_right_flipper")


def _file(tmp_path, topology_line: str):
    text = to_toml(load_robot("b-free")).replace('topology = "pairs"\n', topology_line)
    assert ("topology" in text) == bool(topology_line)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


@settings(max_examples=25, deadline=None)
@given(st.one_of(st.text(max_size=8), st.integers(-5, 5), st.booleans()))
def test_a_topology_other_than_pairs_or_four_is_refused_in_one_line(tmp_path_factory, value):
    if value in ("pairs", "four"):
        return
    shown = f'"{value}"' if isinstance(value, str) else str(value).lower()
    control = any(ord(c) < 32 or ord(c) == 0x7F for c in str(value))  # TOML forbids them, DEL included
    if isinstance(value, str) and any(c in value for c in '"\\') or control:
        return  # not a TOML basic string as written here
    path = _file(tmp_path_factory.mktemp("t"), f"topology = {shown}\n")
    with pytest.raises(ValueError) as err:
        load_robot(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message and "[flippers]" in message and "topology=" in message
    assert "'pairs', 'four'" in message


def test_a_file_without_a_topology_has_pairs_and_records_as_before(tmp_path):
    pairs = load_robot(_file(tmp_path, ""))
    assert pairs.flippers.topology == "pairs" and "topology" not in pairs.to_dict()["flippers"]
    assert pairs.fingerprint() == load_robot("b-free").fingerprint()
    four = load_robot(_file(tmp_path, 'topology = "four"\n'))
    assert four.to_dict()["flippers"]["topology"] == "four" and four.fingerprint() != pairs.fingerprint()
    assert differences(pairs, four) == ["flippers.topology=None vs 'four'"]
    assert load_robot(_write(tmp_path, to_toml(four))) == four  # the printed file loads back equal


def _write(tmp_path, text):
    path = tmp_path / "again.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", sorted(robot_presets()))
def test_every_preset_compiles_its_topologys_hinges_servos_and_sensors(name):
    desc = load_robot(name)
    model = mujoco.MjModel.from_xml_string(robot_mjcf(desc))
    names = [s.name for s in desc.flipper_servos]
    hinges = [model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert [h for h in hinges if h.endswith("_flipper")] == names
    assert [model.actuator(i).name for i in range(model.nu)][:len(names)] == names
    lim = math.radians(desc.servos.limit_deg)
    for n in names:
        j, a = model.joint(n), model.actuator(n)
        np.testing.assert_allclose(j.range, [-lim, lim], rtol=1e-5)
        assert model.dof_damping[j.dofadr[0]] == pytest.approx(desc.servos.damping_nms_per_rad, rel=1e-5)  # 6 digits
        assert a.gainprm[0] == pytest.approx(desc.servos.kp_nm_per_rad, rel=1e-5)
        np.testing.assert_allclose(a.forcerange, [-desc.servos.torque_nm, desc.servos.torque_nm], rtol=1e-5)
        assert model.sensor(f"{n}_pos").type == mujoco.mjtSensor.mjSENS_JOINTPOS


def test_four_flippers_are_four_bodies_with_the_pairs_geoms_and_masses():
    pairs, four = (mujoco.MjModel.from_xml_string(robot_mjcf(load_robot(n))) for n in ("b-free", "b-free-four"))
    assert [s.name for s in load_robot("b-free-four").flipper_servos] == list(FOUR)
    geoms = [pairs.geom(i).name for i in range(pairs.ngeom)]
    assert [four.geom(i).name for i in range(four.ngeom)] == geoms  # the same flippers, hinged apart
    for g in geoms:
        np.testing.assert_allclose(four.geom(g).size, pairs.geom(g).size)
    total = {m: float(sum(m.body_mass)) for m in (pairs, four)}
    assert total[four] == pytest.approx(total[pairs])
    assert four.body(FOUR[0]).parentid[0] == four.body("chassis").id


def test_the_action_layout_proprio_and_privileged_state_follow_the_topology():
    env = gym.make(flipper_rl.ENV_ID, robot="b-free-four", proprioception=True, privileged=True,
                   actions=("flippers", "speed"))
    base = env.unwrapped
    assert env.action_space.shape == (5,)
    assert base.layout.names == (*(f"{n}_target" for n in FOUR), "belt_speed") and base.layout.speed_index == 4
    assert env.observation_space["proprio"].shape == (8,)
    assert env.observation_space["privileged"].shape == (len(privileged_fields(FOUR)),) == (27,)
    assert privileged_fields(FOUR)[12:20] == (*(f"{n}_rad" for n in FOUR), *(f"{n}_radps" for n in FOUR))
    assert privileged_fields() == PRIVILEGED_FIELDS and len(PRIVILEGED_FIELDS) == 23
    with pytest.raises(ValueError, match=r"expected \(5,\) = \(4 flipper targets, then the extra actions\)"):
        env.reset(seed=0)
        env.step(np.zeros(3))
    env.close()
    pairs = gym.make(flipper_rl.ENV_ID, proprioception=True).unwrapped
    assert pairs.layout.names == ("front_flipper_target", "rear_flipper_target")
    assert pairs.observation_space["proprio"].shape == (4,)


@pytest.mark.parametrize("joint", range(4))
def test_one_flipper_commanded_down_moves_that_joint_only(joint):
    env = gym.make(flipper_rl.ENV_ID, robot="b-free-four", proprioception=True, privileged=True)
    obs, _ = env.reset(seed=1)
    action = np.zeros(4, np.float32)
    action[joint] = -0.5  # 45 deg tip down
    for _ in range(8):
        obs, *_ = env.step(action)
    angles = np.degrees(env.unwrapped.robot.flipper_angles_rad)
    assert angles[joint] < -35.0
    assert np.all(np.abs(np.delete(angles, joint)) < 5.0), angles
    np.testing.assert_allclose(obs["proprio"][:4], angles / 90.0, atol=1e-5)
    np.testing.assert_allclose(obs["proprio"][4:], action)
    np.testing.assert_allclose(obs["privileged"][12:16], np.radians(angles), atol=1e-5)
    env.close()


def test_the_scripted_controller_lifts_one_side_onto_a_step_under_one_track():
    env = gym.make(flipper_rl.ENV_ID, robot="b-free-four", terrain="side-step")
    base, controller = env.unwrapped, ScriptedController()
    obs, info = env.reset(seed=0)
    apart = 0.0
    for _ in range(150):
        action = controller.act(obs, base)
        assert action.shape == (4,)
        apart = max(apart, abs(float(action[0] - action[1])))  # front-left against front-right
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    env.close()
    assert info["goal_reached"] and not info["flipped"]
    assert apart > 0.05  # it used the flippers apart


def test_on_two_pairs_the_roll_rule_changes_nothing():
    env = gym.make(flipper_rl.ENV_ID, terrain="side-step")
    base = env.unwrapped
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        a, b = ScriptedController().act(obs, base), ScriptedController(roll_press=0.0).act(obs, base)
        assert a.tobytes() == b.tobytes() and a.shape == (2,)
        obs, *_ = env.step(a)
    env.close()
    assert len(TOPOLOGIES["pairs"]) == 2


def test_a_four_flipper_policy_exports_and_the_runtime_drives_it(tmp_path):
    import torch

    from flipper_rl.agents.net_config import NetConfig
    from flipper_rl.agents.networks import build_actor
    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.policies.actor import Policy
    from flipper_rl.deploy import Runtime, RuntimeConfig
    from flipper_rl.export import export_policy_dir
    from flipper_rl.storage import save_checkpoint

    kwargs = {"proprioception": True, "robot": "b-free-four"}
    env = gym.make(flipper_rl.ENV_ID, **kwargs)
    spec = ObsSpec.from_space(env.observation_space)
    torch.manual_seed(0)
    cfg = NetConfig(conv_filters=(4, 8), vector_dim=16, hidden=(32, 32))  # conftest's SMALL_NET: small enough
    policy = Policy(build_actor(spec, 4, cfg).eval(), spec, -np.ones(4), np.ones(4), cfg, "td3", flipper_rl.ENV_ID,
                    kwargs)
    save_checkpoint(tmp_path / "policy.pt", {"kind": "policy", "policy": policy.to_payload()})
    contract = export_policy_dir(str(tmp_path / "policy.pt"), tmp_path / "model")
    comps = contract["outputs"][1]["components"]
    assert [c["name"] for c in comps] == [f"{n}_target" for n in FOUR]
    proprio = next(i for i in contract["inputs"] if i["name"] == "proprio")
    assert [c["name"] for c in proprio["components"][:4]] == [f"{n}_angle" for n in FOUR]
    rt = Runtime(tmp_path / "model", config=RuntimeConfig(imu_mode="latest"))
    assert rt.n_flippers == 4
    obs, _ = env.reset(seed=3)
    base = env.unwrapped
    for k in range(6):
        t = k * 0.25
        rt.depth("front", obs["front_depth"][-1], t)
        rt.depth("back", obs["back_depth"][-1], t)
        rt.imu(t, base.latest_imu[:3], base.latest_imu[3:])
        assert rt.joints(t, *base.robot.flipper_angles_rad)
        command = rt.step(t)
        assert command.status == "ok" and command.command.shape == (4,)
        assert np.max(np.abs(command.action - policy(obs))) <= 1e-5
        obs, *_ = env.step(command.action)
    env.close()
    assert not rt.joints(2.0, 0.0, 0.0) and rt.rejected["joints"] == 1  # two angles for four servos
    with pytest.raises(ValueError, match="has 2 angles; allowed: 4"):
        Runtime(tmp_path / "model", config=RuntimeConfig(safe_flippers_rad=(0.0, 0.0)))


def test_a_map_with_topology_four_imports_a_servo_per_joint(tmp_path):
    """The fixture tracker's joints have effort 60 N m and velocity 1.5 rad/s: two pairs of 120 N m (damping
    80), or four servos of 60 N m (damping 40), the same speed; everything else is the same robot."""
    from pathlib import Path

    from flipper_rl.sim.robot_import import import_robot

    tracker = Path(__file__).parent / "data" / "fixture_tracker"
    text = (tracker / "fixture_tracker.map.toml").read_text().replace('fixture_tracker = "."',
                                                                     f'fixture_tracker = "{tracker}"')
    robots = {}
    for topology in ("pairs", "four", "six"):
        path = tmp_path / f"{topology}.toml"
        path.write_text(text.replace("tip_radius_m = 0.05", f'tip_radius_m = 0.05\ntopology = "{topology}"'))
        if topology == "six":
            with pytest.raises(ValueError, match=r"topology='six'; allowed: 'pairs', 'four'"):
                import_robot(tracker / "fixture_tracker.urdf", path)
            continue
        robots[topology] = import_robot(tracker / "fixture_tracker.urdf", path)
    pairs, four = robots["pairs"].description, robots["four"].description
    assert (pairs.servos.torque_nm, four.servos.torque_nm) == (120.0, 60.0)
    assert (pairs.servos.damping_nms_per_rad, four.servos.damping_nms_per_rad) == (80.0, 40.0)
    assert four.flippers.topology == "four" and len(four.flipper_servos) == 4
    assert any("60 N m per flipper" in note for note in robots["four"].notes)
    same = {k: v for k, v in pairs.to_dict().items() if k != "servos"}
    assert {k: v for k, v in four.to_dict().items() if k != "servos"} == {
        **same, "flippers": {**same["flippers"], "topology": "four"}}
