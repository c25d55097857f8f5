"""DAgger's protocol methods one by one (pinned by mutation testing: ``scripts/mutation.py dagger``):
flight choice, the executed action's noise and clipping, labels, rounds, the policy and checkpoints.
Each test drives the real stairs env for a few steps at most."""

from __future__ import annotations

import copy
import re

import gymnasium as gym
import numpy as np
import pytest
import torch

import flipper_rl
from flipper_rl.agents.algorithms import dagger as dagger_module
from flipper_rl.agents.algorithms.dagger import DAgger, DAggerConfig
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.protocol import Transition
from flipper_rl.sim.terrain.stairs import PRESETS


@pytest.fixture(scope="module")
def env():
    return gym.make(flipper_rl.ENV_ID, proprioception=True)


def _agent(env, seed: int = 0, **overrides) -> DAgger:
    return DAgger(DAggerConfig(**overrides), ObsSpec.from_space(env.observation_space), env.action_space,
                  np.random.SeedSequence(seed))


def _steps(env, agent, n: int, end_episode: bool = False):
    """``n`` acted and observed steps; the last one ends the episode (truncated) if ``end_episode``."""
    obs, _ = env.reset(seed=0)
    for i in range(n):
        action = agent.act(obs, env.unwrapped)
        nxt, reward, _, _, info = env.step(action)
        agent.observe(Transition(obs, action, reward, nxt, False, end_episode and i == n - 1, info))
        obs = nxt
    return obs


def test_only_the_stairs_env_is_accepted(env):
    with pytest.raises(ValueError, match=r"env_id=.Pendulum-v1.: dagger needs one of " + flipper_rl.ENV_ID):
        DAgger(DAggerConfig(), ObsSpec.from_space(env.observation_space), env.action_space,
               np.random.SeedSequence(0), env_id="Pendulum-v1")


def test_a_network_that_is_not_a_net_config_is_refused_by_name():
    with pytest.raises(ValueError, match=re.escape("network={'hidden': 3} is not a NetConfig")):
        DAggerConfig(network={"hidden": 3})


def test_a_new_agent_starts_at_round_zero_with_an_eval_mode_student(env):
    agent = _agent(env, lr=3e-3, capacity=77)
    assert not agent.actor.training
    assert agent.iteration == 0 and agent.episodes_in_round == 0 and agent.beta == 1.0
    assert agent.finished is False and agent.milestone is False
    assert agent.dataset.capacity == 77 and agent.dataset.size == 0
    assert agent.optimizer.param_groups[0]["lr"] == 3e-3
    np.testing.assert_array_equal(agent.low, env.action_space.low)
    np.testing.assert_array_equal(agent.high, env.action_space.high)


@pytest.mark.parametrize("fraction", [0.0, 0.3, 1.0])
def test_begin_episode_resets_the_expert_and_draws_the_standard_flight_at_its_share(env, fraction):
    agent = _agent(env, seed=4, standard_fraction=fraction)
    resets = []
    agent.expert.reset = lambda *a, **k: resets.append(1)
    choices = [agent.begin_episode() for _ in range(50)]
    draws = np.random.default_rng(np.random.SeedSequence(4)).random(50)  # the agent's own stream
    assert len(resets) == 50
    for choice, u in zip(choices, draws, strict=True):
        assert choice == ({"stairs": PRESETS["standard"]} if u < fraction else None)


def test_executed_action_is_the_label_plus_the_configured_noise_clipped_to_the_box(env):
    agent = _agent(env, seed=2, action_noise_std=0.7)  # round 0: beta = 1, the expert drives
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(np.random.SeedSequence(2))
    for _ in range(12):
        action = agent.act(obs, env.unwrapped)
        assert rng.random() < 1.0  # the mixing draw
        want = np.clip(agent._label + 0.7 * rng.standard_normal(2), -1.0, 1.0).astype(np.float32)
        assert action.dtype == np.float32
        np.testing.assert_array_equal(action, want)
        obs, *_ = env.step(action)
    big = _agent(env, seed=3, action_noise_std=2.0)
    actions = np.array([big.act(obs, env.unwrapped) for _ in range(40)])
    assert actions.min() == -1.0 and actions.max() == 1.0  # clipped, not wrapped or dropped


def test_observe_stores_the_label_once_and_counts_finished_episodes(env):
    agent = _agent(env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"observe\(\) without act\(\)"):
        agent.observe(Transition(obs, np.zeros(2, np.float32), 0.0, obs, False, False, {}))
    for terminated, truncated, episodes in ((False, False, 0), (True, False, 1), (False, True, 2)):
        action = agent.act(obs, env.unwrapped)
        label = agent._label.copy()
        agent.observe(Transition(obs, action, 0.0, obs, terminated, truncated, {}))
        np.testing.assert_array_equal(agent.dataset.actions[agent.dataset.size - 1], label)
        assert agent.episodes_in_round == episodes
        with pytest.raises(RuntimeError):  # the label is used once
            agent.observe(Transition(obs, action, 0.0, obs, False, False, {}))
    assert agent.dataset.size == 3


def test_update_retrains_only_at_the_end_of_a_round(env, monkeypatch):
    calls = []

    def fake_bc_epoch(actor, optimizer, dataset, batch_size, rng, shift_px, aux):
        assert aux is None  # no auxiliary head unless asked for
        calls.append((actor, optimizer, dataset, batch_size, rng, shift_px))
        return 10.0 - len(calls)

    monkeypatch.setattr(dagger_module, "bc_epoch", fake_bc_epoch)
    agent = _agent(env, episodes_per_iteration=2, epochs_per_iteration=3, iterations=2, batch_size=7,
                   beta_decay=0.5, augment_shift_px=3)
    _steps(env, agent, 3, end_episode=True)
    assert agent.update() == {} and calls == [] and agent.iteration == 0  # one episode of two
    _steps(env, agent, 2, end_episode=True)
    out = agent.update()
    assert out == {"bc_loss": 7.0, "dataset_size": 5.0, "beta": 1.0, "round": 1.0}  # the last epoch's loss
    assert len(calls) == 3
    assert all(c == (agent.actor, agent.optimizer, agent.dataset, 7, agent.rng, 3) for c in calls)
    assert agent.iteration == 1 and agent.episodes_in_round == 0 and agent.milestone
    assert not agent.finished and agent.beta == 0.5
    _steps(env, agent, 1, end_episode=True)
    assert agent.update() == {}  # a new round needs two episodes again
    _steps(env, agent, 1, end_episode=True)
    out = agent.update()
    assert out["beta"] == 0.5 and out["round"] == 2.0 and out["dataset_size"] == 7.0
    assert agent.finished  # iterations = 2 rounds done


def test_policy_is_the_student_named_dagger(env):
    agent = _agent(env, network=NetConfig())
    policy = agent.policy()
    assert policy.actor is agent.actor and policy.algo == "dagger" and policy.env_id == flipper_rl.ENV_ID
    assert policy.network == agent.cfg.network
    np.testing.assert_array_equal(policy.low, env.action_space.low)
    np.testing.assert_array_equal(policy.high, env.action_space.high)


@pytest.mark.parametrize("iterations", [1, 3])
def test_checkpoint_round_trip_restores_every_part(env, iterations):
    agent = _agent(env, episodes_per_iteration=1, epochs_per_iteration=1, iterations=1, batch_size=4)
    _steps(env, agent, 4, end_episode=True)
    agent.update()
    _steps(env, agent, 2)  # mid-round: one episode not finished yet
    agent.episodes_in_round = 5  # a distinct value to restore
    state = agent.state_dict()
    assert set(state) == {"actor", "optimizer", "dataset", "rng", "iteration", "episodes_in_round"}
    other = _agent(env, seed=9, episodes_per_iteration=1, epochs_per_iteration=1, iterations=iterations,
                   batch_size=4)
    other.load_state_dict(state)
    for a, b in zip(agent.actor.state_dict().values(), other.actor.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert other.optimizer.state_dict()["state"].keys() == agent.optimizer.state_dict()["state"].keys()
    assert len(other.optimizer.state_dict()["state"]) > 0
    assert other.dataset.size == agent.dataset.size == 6 and other.dataset.cursor == agent.dataset.cursor
    np.testing.assert_array_equal(other.dataset.actions[:6], agent.dataset.actions[:6])
    assert other.rng.random() == agent.rng.random()
    assert other.iteration == 1 and other.episodes_in_round == 5
    assert other.finished is (iterations == 1)  # a resume may raise iterations


def test_loading_a_checkpoint_copies_the_optimiser_state_it_is_given(env):
    """Training after a load must not write into the checkpoint it was loaded from (Adam's moments)."""
    agent = _agent(env, episodes_per_iteration=1, epochs_per_iteration=1, iterations=3, batch_size=4)
    _steps(env, agent, 4, end_episode=True)
    agent.update()
    state = copy.deepcopy(agent.state_dict())
    saved = copy.deepcopy(state["optimizer"])
    other = _agent(env, seed=9, episodes_per_iteration=1, epochs_per_iteration=1, iterations=3, batch_size=4)
    other.load_state_dict(state)
    _steps(env, other, 4, end_episode=True)
    assert other.update()["round"] == 2.0  # a second round trained the restored student
    assert saved["state"], "Adam has moments to compare"
    for k, v in saved["state"].items():
        for name, t in v.items():
            assert torch.equal(t, state["optimizer"]["state"][k][name]), name
