"""TD targets: terminations stop bootstrapping, truncations do not."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from flipper_rl.agents.algorithms.ddpg import DDPG, DDPGConfig, td_target
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.replay import ReplayBuffer


def test_td_target_formula():
    r = torch.tensor([[1.0], [2.0]])
    q = torch.tensor([[10.0], [10.0]])
    y = td_target(r, torch.tensor([[1.0], [0.0]]), q, 0.9)
    torch.testing.assert_close(y, torch.tensor([[1.0], [11.0]]))


def test_replay_marks_terminated_not_truncated_and_agent_bootstraps_accordingly():
    env = gym.make("Pendulum-v1")
    spec = ObsSpec.from_space(env.observation_space)
    buffer = ReplayBuffer(spec, 1, 10, seed=0)
    obs = np.array([1.0, 0.0, 0.5], np.float32)
    nxt = np.array([0.0, 1.0, -0.5], np.float32)
    buffer.add(obs, np.array([0.1], np.float32), 3.0, nxt, terminated=True, truncated=False)
    buffer.add(obs, np.array([0.2], np.float32), 5.0, nxt, terminated=False, truncated=True)
    torch.manual_seed(0)
    agent = DDPG(DDPGConfig(gamma=0.9), spec, env.action_space, np.random.SeedSequence(0))
    batch = buffer.sample(32)
    term = batch.terminated[:, 0]
    is_trunc = batch.actions[:, 0] > 0.15
    assert torch.all(term[is_trunc] == 0) and torch.all(term[~is_trunc] == 1)
    with torch.no_grad():
        next_q = agent.critic_target(batch.next_obs, agent.actor_target(batch.next_obs))
    y = td_target(batch.rewards, batch.terminated, next_q, 0.9)
    torch.testing.assert_close(y[~is_trunc], batch.rewards[~is_trunc])
    torch.testing.assert_close(y[is_trunc], batch.rewards[is_trunc] + 0.9 * next_q[is_trunc])
    assert torch.all(next_q != 0)  # so the two cases really differ
