"""DAgger with a trained policy as its expert (``DAggerConfig.expert``): a teacher that reads the
privileged state labels the states of a camera student that does not."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from flipper_rl.agents.algorithms.dagger import DAgger, DAggerConfig, PolicyExpert
from flipper_rl.agents.algorithms.sac import SAC, SACConfig
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.protocol import Transition
from flipper_rl.storage import save_checkpoint

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py
TINY = NetConfig(hidden=(8,), conv_filters=(2,), vector_dim=4)


def _teacher_file(tmp_path, env, seed: int = 0):
    """A privileged SAC actor saved as a checkpoint, and the policy it is."""
    torch.manual_seed(seed)
    teacher = SAC(SACConfig(network=NetConfig(actor_privileged=True, critic_depth=False, hidden=(16,), vector_dim=8),
                            asymmetric_critic=True, batch_size=8, buffer_size=64, learning_starts=10),
                  ObsSpec.from_space(env.observation_space), env.action_space, np.random.SeedSequence(seed), SYNTH_ID)
    policy = teacher.policy()
    path = tmp_path / f"teacher{seed}.pt"
    save_checkpoint(path, {"kind": "policy", "policy": policy.to_payload()})
    return path, policy


def test_the_labels_are_the_teachers_actions_and_the_student_reads_no_privileged_state(tmp_path):
    env = gym.make(SYNTH_ID, episode_len=10, privileged=True)
    path, teacher = _teacher_file(tmp_path, env)
    spec = ObsSpec.from_space(env.observation_space)
    agent = DAgger(DAggerConfig(network=TINY, expert=str(path), action_noise_std=0.0), spec, env.action_space,
                   np.random.SeedSequence(0), SYNTH_ID)
    assert isinstance(agent.expert, PolicyExpert)
    obs, _ = env.reset(seed=3)
    action = agent.act(obs, env.unwrapped)  # round 0: the expert acts
    nxt, reward, terminated, truncated, info = env.step(action)
    agent.observe(Transition(obs, action, reward, nxt, terminated, truncated, info))
    np.testing.assert_allclose(agent.dataset.actions[0], teacher(obs), rtol=0, atol=1e-6)  # bounds are [-1, 1]
    np.testing.assert_allclose(action, teacher(obs), rtol=0, atol=1e-6)
    assert "privileged" in [k.name for k in teacher.spec.keys]
    assert "privileged" not in [k.name for k in agent.policy().spec.keys]
    other = PolicyExpert(str(_teacher_file(tmp_path, env, seed=5)[0]), spec, env.action_space)
    assert not np.allclose(other.act(obs), agent.expert.act(obs))


def test_an_expert_that_reads_what_the_env_does_not_give_is_refused_by_name(tmp_path):
    path, _ = _teacher_file(tmp_path, gym.make(SYNTH_ID, episode_len=10, privileged=True))
    env = gym.make(SYNTH_ID, episode_len=10)
    with pytest.raises(ValueError, match=r"expert=.*teacher0\.pt.* reads \['privileged'\], which the training env "
                                         r"does not give \(for the privileged state: privileged=True\)"):
        DAgger(DAggerConfig(network=TINY, expert=str(path)), ObsSpec.from_space(env.observation_space),
               env.action_space, np.random.SeedSequence(0), SYNTH_ID)


def test_an_expert_that_is_not_there_is_refused_by_name(tmp_path):
    env = gym.make(SYNTH_ID, episode_len=10, privileged=True)
    with pytest.raises(ValueError, match=r"expert=.*nowhere\.pt"):
        DAgger(DAggerConfig(network=TINY, expert=str(tmp_path / "nowhere.pt")),
               ObsSpec.from_space(env.observation_space), env.action_space, np.random.SeedSequence(0), SYNTH_ID)


def test_an_expert_acting_in_other_bounds_is_refused(tmp_path):
    env = gym.make(SYNTH_ID, episode_len=10, privileged=True)
    path, policy = _teacher_file(tmp_path, env)
    policy.high = policy.high * 2
    save_checkpoint(path, {"kind": "policy", "policy": policy.to_payload()})
    with pytest.raises(ValueError, match=r"expert=.* acts in .* the env in"):
        PolicyExpert(str(path), ObsSpec.from_space(env.observation_space), env.action_space)
