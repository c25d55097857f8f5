"""The Lagrangian algorithms (SAC and TD3 with :mod:`flipper_rl.agents.lagrange`): the stored reward is penalised by
lambda times the step's cost, and lambda follows each episode's cost against the limit, clipped to [0, lambda_max],
and resumes with the agent. Every test runs on both."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from flipper_rl.agents.algorithms.sac import SAC
from flipper_rl.agents.algorithms.td3 import TD3
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.registry import algorithm

NET = NetConfig(hidden=(16, 16), vector_dim=8)
ALGOS = {"sac-lag": SAC, "td3-lag": TD3}


@pytest.fixture(params=sorted(ALGOS))
def algo(request):
    return request.param


def _agent(algo: str, **cfg):
    torch.manual_seed(0)
    config_cls, agent_cls = algorithm(algo)
    spec = ObsSpec.from_space(spaces.Box(-1.0, 1.0, (3,), np.float32))
    return agent_cls(config_cls(network=NET, **cfg), spec, spaces.Box(-1.0, 1.0, (2,), np.float32),
                     np.random.SeedSequence(0))


def test_each_is_its_algorithm_with_the_multiplier_saved(algo):
    agent = _agent(algo)
    assert isinstance(agent, ALGOS[algo]) and "lagrange" in agent.SAVED
    assert set(ALGOS[algo].SAVED) < set(agent.SAVED)


def _episode(agent, costs: list[float], reward: float = 1.0, env_index: int = 0) -> None:
    obs = np.zeros(3, np.float32)
    for i, cost in enumerate(costs):
        done = i == len(costs) - 1
        agent.observe(Transition(obs, np.zeros(2, np.float32), reward, obs, done, False, {"cost": cost},
                                 env_index=env_index, first=i == 0))


def test_lambda_follows_each_episodes_cost_against_the_limit(algo):
    agent = _agent(algo, cost_limit=1.0, lambda_lr=0.5, lambda_max=3.0)
    assert agent.lagrange_multiplier == 0.0
    _episode(agent, [0.0, 2.0, 1.0])  # cost 3: 2 over the limit
    assert agent.lagrange_multiplier == pytest.approx(1.0)
    _episode(agent, [0.0, 0.0])  # cost 0: 1 under
    assert agent.lagrange_multiplier == pytest.approx(0.5)
    _episode(agent, [0.0])
    _episode(agent, [0.0])
    assert agent.lagrange_multiplier == 0.0  # never below 0
    for _ in range(5):
        _episode(agent, [3.0, 3.0])
    assert agent.lagrange_multiplier == 3.0  # never above lambda_max


def test_the_stored_reward_is_penalised_by_the_lambda_of_its_step(algo):
    agent = _agent(algo, cost_limit=0.0, lambda_lr=1.0, lambda_init=2.0)
    _episode(agent, [1.0, 0.0], reward=5.0)
    stored = agent.buffer._rewards[:2, 0].tolist()
    assert stored == [5.0 - 2.0 * 1.0, 5.0]
    assert agent.lagrange_multiplier == pytest.approx(3.0)


def test_envs_keep_their_own_episode_costs_and_a_resume_keeps_lambda(algo):
    agent = _agent(algo, cost_limit=0.0, lambda_lr=1.0)
    obs = np.zeros(3, np.float32)
    agent.observe(Transition(obs, np.zeros(2, np.float32), 0.0, obs, False, False, {"cost": 2.0}, 0, True))
    agent.observe(Transition(obs, np.zeros(2, np.float32), 0.0, obs, True, False, {"cost": 1.0}, 1, True))
    assert agent.lagrange_multiplier == pytest.approx(1.0)  # env 1's episode alone
    state = agent.state_dict()
    again = _agent(algo, cost_limit=0.0, lambda_lr=1.0)
    again.load_state_dict(state)
    for a in (agent, again):
        a.observe(Transition(obs, np.zeros(2, np.float32), 0.0, obs, True, False, {"cost": 0.5}, 0, False))
    assert agent.lagrange_multiplier == again.lagrange_multiplier == pytest.approx(1.0 + 2.5)


@pytest.mark.parametrize("cost", [float("nan"), -1.0, float("inf")])
def test_a_bad_cost_is_refused_by_name(algo, cost):
    with pytest.raises(ValueError, match="info\\['cost'\\]"):
        _episode(_agent(algo), [cost])


def test_a_missing_cost_counts_as_none(algo):
    agent = _agent(algo, cost_limit=0.0, lambda_lr=1.0, lambda_init=1.0)
    obs = np.zeros(3, np.float32)
    agent.observe(Transition(obs, np.zeros(2, np.float32), 1.0, obs, True, False, {}, 0, True))
    assert agent.lagrange_multiplier == 1.0 and agent.buffer._rewards[0, 0] == 1.0
