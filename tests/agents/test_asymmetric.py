"""Asymmetric critics: the critic sees the privileged state, the actor and the deployed policy never do."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flipper_rl
from flipper_rl.agents.obs import PRIVILEGED_KEY
from flipper_rl.agents.policies.actor import load_policy
from flipper_rl.sim.privileged import PRIVILEGED_FIELDS
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.run import train


def test_stairs_env_privileged_state_matches_the_simulator():
    env = gym.make(flipper_rl.ENV_ID, privileged=True)
    obs, _ = env.reset(seed=0)
    for _ in range(12):
        obs, *_ = env.step(np.array([0.5, 0.0], np.float32))
    state = dict(zip(PRIVILEGED_FIELDS, obs[PRIVILEGED_KEY], strict=True))
    truth = env.unwrapped.true_state()
    stairs = truth["stairs"]
    assert state["x_m"] == pytest.approx(truth["position_m"][0] - stairs.first_riser_x, abs=1e-5)
    assert state["pitch_rad"] == pytest.approx(truth["pitch_rad"], abs=1e-5)
    assert state["front_flipper_rad"] == pytest.approx(truth["flipper_angles_rad"][0], abs=1e-5)
    assert (state["rise_m"], state["num_steps"]) == pytest.approx((stairs.rise_m, stairs.num_steps))
    assert state["vx_mps"] == pytest.approx(0.2, abs=0.08)  # driving forward at about the belt speed
    assert state["to_goal_m"] == pytest.approx(stairs.goal_x - truth["position_m"][0], abs=1e-5)
    assert "privileged" not in gym.make(flipper_rl.ENV_ID).observation_space.spaces


def test_ddpg_asymmetric_critic_sees_privileged_and_the_policy_does_not(tmp_path, synth_config):
    cfg = synth_config(env_kwargs={"episode_len": 30, "privileged": True}, asymmetric_critic=True, total_steps=60)
    train(cfg, tmp_path, progress=False)
    critic = load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]["critic"]
    assert any(k.startswith(f"encoder.branches.{PRIVILEGED_KEY}.") for k in critic)
    policy = load_policy(tmp_path)
    assert PRIVILEGED_KEY not in {k.name for k in policy.spec.keys}
    assert PRIVILEGED_KEY not in dict(policy.actor.encoder.branches.named_children())
    plain = gym.make("FlipperSynthetic-v0")  # deploys where no privileged state exists
    policy.check_spaces(plain.observation_space, plain.action_space, "plain")
    assert policy(plain.reset(seed=0)[0]).shape == (2,)


def test_asymmetric_critic_without_privileged_obs_is_a_clear_error(tmp_path, synth_config):
    with pytest.raises(ValueError, match="privileged=True"):
        train(synth_config(asymmetric_critic=True), tmp_path, progress=False)


def test_state_only_critic_reads_no_camera(synth_config):
    from flipper_rl.agents.net_config import NetConfig
    from flipper_rl.agents.networks import build_critic
    from flipper_rl.agents.obs import ObsSpec

    space = gym.make("FlipperSynthetic-v0", privileged=True).observation_space
    spec = ObsSpec.from_space(space)
    critic = build_critic(spec, 2, NetConfig(critic_depth=False), privileged=True)
    assert set(critic.encoder.branches) == {"imu", PRIVILEGED_KEY}
    camera_only = ObsSpec.from_space(gym.spaces.Dict({"front_depth": gym.spaces.Box(0, 4.5, (4, 34, 34))}))
    with pytest.raises(ValueError, match="critic_depth"):
        build_critic(camera_only, 2, NetConfig(critic_depth=False))
