"""DDPG piece by piece against a hand-written reference (pinned by mutation testing:
``scripts/mutation.py ddpg``): the config's refusals, what the constructor wires up, one gradient step
against Algorithm 1 written out, the update schedule, the transition stored, and the checkpoint."""

from __future__ import annotations

import contextlib
import copy
import re

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from gymnasium import spaces

from flipper_rl.agents.algorithms.ddpg import DDPG, DDPGConfig
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.encoder import input_memory_format
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.noise import GaussianNoise, OUNoise
from flipper_rl.agents.obs import BOX_KEY, PRIVILEGED_KEY, ObsSpec
from flipper_rl.agents.protocol import Transition

OBS_SPACE = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACTION_SPACE = spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32))
NET = NetConfig(hidden=(16, 16), vector_dim=8)


def _agent(seed: int = 0, device: str = "cpu", space: spaces.Space = OBS_SPACE, **overrides) -> DDPG:
    torch.manual_seed(seed)
    cfg = DDPGConfig(**{"network": NET, "batch_size": 8, "buffer_size": 64, **overrides})
    return DDPG(cfg, ObsSpec.from_space(space), ACTION_SPACE, np.random.SeedSequence(seed), env_id="Env-v0",
                device=device)


def _batch(n: int = 16, seed: int = 1) -> Batch:
    g = torch.Generator().manual_seed(seed)
    obs = torch.rand(n, 3, generator=g) * 2 - 1
    return Batch({BOX_KEY: obs}, torch.rand(n, 2, generator=g) * 2 - 1, torch.randn(n, 1, generator=g),
                 {BOX_KEY: torch.rand(n, 3, generator=g) * 2 - 1}, (torch.rand(n, 1, generator=g) < 0.3).float())


def _transition(i: int, terminated: bool = False, truncated: bool = False) -> Transition:
    obs = np.array([i / 10, -i / 10, 0.5], np.float32)
    return Transition(obs, np.array([i / 100, -i / 100], np.float32), float(i), obs + 0.01, terminated, truncated, {})


def _params(net) -> list[torch.Tensor]:
    return [p.detach().clone() for p in net.parameters()]


# --- config ------------------------------------------------------------------------------------------

def test_config_refusals_name_the_numbers_and_the_rule():
    with pytest.raises(ValueError, match=re.escape("batch_size=65 exceeds buffer_size=64")):
        DDPGConfig(batch_size=65, buffer_size=64)
    assert DDPGConfig(batch_size=64, buffer_size=64).batch_size == 64  # equal is fine
    with pytest.raises(ValueError, match=re.escape("noise_theta=0.6 with noise_dt=2.0: their product must be "
                                                   "at most 1 (the OU step overshoots its mean beyond that)")):
        DDPGConfig(noise_theta=0.6, noise_dt=2.0)
    assert DDPGConfig(noise_theta=0.5, noise_dt=2.0).noise_theta == 0.5  # product exactly 1 is fine
    with pytest.raises(ValueError, match=re.escape("network={'hidden': 3} is not a NetConfig")):
        DDPGConfig(network={"hidden": 3})


# --- construction ----------------------------------------------------------------------------------

def test_constructor_wires_networks_optimisers_replay_and_noise_from_the_config():
    agent = _agent(actor_lr=2e-4, critic_lr=3e-3, buffer_size=50, noise="ou", noise_sigma=0.4,
                   noise_theta=0.3, noise_dt=0.5, noise_mu=0.1)
    assert agent.action_dim == 2 and agent.env_id == "Env-v0" and agent.device == torch.device("cpu")
    np.testing.assert_array_equal(agent.low, [-2.0, 0.0])
    np.testing.assert_array_equal(agent.high, [2.0, 1.0])
    assert agent.actor_opt.param_groups[0]["lr"] == 2e-4 and agent.critic_opt.param_groups[0]["lr"] == 3e-3
    for opt, net in ((agent.actor_opt, agent.actor), (agent.critic_opt, agent.critic)):
        assert {id(p) for g in opt.param_groups for p in g["params"]} == {id(p) for p in net.parameters()}
    for net, target in ((agent.actor, agent.actor_target), (agent.critic, agent.critic_target)):
        assert target is not net
        assert all(torch.equal(a, b) for a, b in zip(net.parameters(), target.parameters(), strict=True))
        assert not any(p.requires_grad for p in target.parameters())
    assert agent.buffer.capacity == 50 and agent.buffer.action_dim == 2
    assert agent.buffer.memory_format == agent.memory_format == input_memory_format(NET.net)
    assert _agent(network=NetConfig(hidden=(16, 16), vector_dim=8, net="3d")).buffer.memory_format == \
        torch.contiguous_format
    assert _agent(network=NetConfig(hidden=(16, 16), vector_dim=8, net="2d")).buffer.memory_format == \
        torch.channels_last
    assert isinstance(agent.noise, OUNoise)
    assert (agent.noise.sigma, agent.noise.theta, agent.noise.dt, agent.noise.mu) == (0.4, 0.3, 0.5, 0.1)
    assert agent.noise.size == 2
    assert (agent.steps, agent.n_updates, agent.update_credit) == (0, 0, 0.0)
    assert agent.finished is False and agent.milestone is False and DDPG.ends_itself is False
    gauss = _agent(noise="gaussian", noise_sigma=0.7, noise_mu=-0.2)
    assert isinstance(gauss.noise, GaussianNoise) and (gauss.noise.sigma, gauss.noise.mu) == (0.7, -0.2)


def test_the_device_argument_reaches_networks_targets_replay_and_policy():
    """On torch's data-less "meta" device (there on every machine): nothing may stay on the CPU."""
    agent = _agent(device="meta")
    for name in ("actor", "critic", "actor_target", "critic_target"):
        assert {p.device.type for p in getattr(agent, name).parameters()} == {"meta"}, name
    assert agent.buffer.device == torch.device("meta") and agent.policy().device == torch.device("meta")


def test_asymmetric_critic_reads_the_privileged_state_and_the_actor_never_does():
    space = spaces.Dict({"imu": spaces.Box(-1.0, 1.0, (3,), np.float32),
                         PRIVILEGED_KEY: spaces.Box(-1.0, 1.0, (4,), np.float32)})
    obs = {"imu": torch.rand(5, 3), PRIVILEGED_KEY: torch.rand(5, 4)}
    other = {**obs, PRIVILEGED_KEY: obs[PRIVILEGED_KEY] + 0.5}
    action = torch.rand(5, 2)
    with torch.no_grad():
        for asymmetric in (True, False):
            agent = _agent(space=space, asymmetric_critic=asymmetric)
            moved = not torch.equal(agent.critic(obs, action), agent.critic(other, action))
            assert moved is asymmetric
            target_moved = not torch.equal(agent.critic_target(obs, action), agent.critic_target(other, action))
            assert target_moved is asymmetric
            assert torch.equal(agent.actor(obs), agent.actor(other))
    with pytest.raises(ValueError, match="asymmetric_critic=True needs the 'privileged' observation"):
        _agent(asymmetric_critic=True)


def test_seed_streams_are_separate_and_reproducible():
    a, b, c = _agent(seed=0), _agent(seed=0), _agent(seed=1)
    for agent in (a, b, c):
        for i in range(10):
            agent.observe(_transition(i))
    ra, rb, rc = (agent.buffer.sample(8).rewards.clone() for agent in (a, b, c))  # each one's first draw
    assert torch.equal(ra, rb) and not torch.equal(ra, rc)
    assert np.array_equal(a.noise.sample(), b.noise.sample())
    assert a.rng.random() == b.rng.random() != c.rng.random()
    # the three streams are distinct children of the seed: warm-up draws are not the noise's draws
    ss = np.random.SeedSequence(0).spawn(3)
    assert a.rng.random() == np.random.default_rng(ss[2]).random(2)[1]


def test_autocast_only_with_amp_bf16():
    assert isinstance(_agent()._autocast(), contextlib.nullcontext)
    ctx = _agent(amp_bf16=True)._autocast()
    assert isinstance(ctx, torch.autocast) and ctx.fast_dtype == torch.bfloat16 and ctx.device == "cpu"


def test_begin_episode_resets_the_noise_and_keeps_the_envs_terrain():
    agent = _agent(noise="ou")
    for _ in range(5):
        agent.noise.sample()
    assert not np.allclose(agent.noise.x, agent.noise.mu)
    assert agent.begin_episode() is None
    np.testing.assert_array_equal(agent.noise.x, np.full(2, agent.noise.mu))


def test_policy_names_the_algorithm_and_the_env():
    agent = _agent()
    policy = agent.policy()
    assert policy.actor is agent.actor and policy.algo == "ddpg" and policy.env_id == "Env-v0"
    assert policy.network == NET and policy.device == agent.device
    np.testing.assert_array_equal(policy.low, agent.low)
    np.testing.assert_array_equal(policy.high, agent.high)


def test_deterministic_is_the_actor_output_of_the_single_observation():
    agent = _agent()
    obs = {BOX_KEY: torch.tensor([[0.2, -0.4, 0.9]])}
    out = agent.deterministic(obs)
    assert out.shape == (2,) and out.dtype == np.float32
    with torch.no_grad():
        np.testing.assert_array_equal(out, agent.actor(obs)[0].numpy())


# --- storage and schedule --------------------------------------------------------------------------

def test_observe_stores_the_transition_with_terminated_not_truncated_as_the_mask():
    agent = _agent()
    agent.observe(_transition(3, terminated=True))
    agent.observe(_transition(4, truncated=True))
    assert agent.steps == 2 and len(agent.buffer) == 2
    batch = agent.buffer.sample(32)
    for row in range(32):
        i = round(float(batch.rewards[row, 0]))
        t = _transition(i)
        np.testing.assert_array_equal(batch.obs[BOX_KEY][row].numpy(), t.obs)
        np.testing.assert_array_equal(batch.next_obs[BOX_KEY][row].numpy(), t.next_obs)
        np.testing.assert_array_equal(batch.actions[row].numpy(), t.action)
        assert batch.terminated[row, 0].item() == (1.0 if i == 3 else 0.0)


def test_no_update_before_learning_starts_even_with_a_full_batch(monkeypatch):
    agent = _agent(learning_starts=10, batch_size=4)
    calls = []
    monkeypatch.setattr(agent, "gradient_step", lambda batch: calls.append(batch) or {"x": torch.tensor(1.0)})
    for i in range(9):
        agent.observe(_transition(i))
        assert agent.update() == {}
    assert calls == [] and agent.update_credit == 0.0
    agent.observe(_transition(9))  # the 10th step: learning starts
    assert agent.update() == {"x": 1.0, "updates": 1.0}
    assert len(calls) == 1 and calls[0].actions.shape == (4, 2)


def test_half_an_update_per_step_updates_every_other_step(monkeypatch):
    agent = _agent(learning_starts=0, batch_size=2, updates_per_step=0.5)
    monkeypatch.setattr(agent, "gradient_step", lambda batch: {"critic_loss": torch.tensor(2.0)})
    for i in range(2):
        agent.observe(_transition(i))
    outs = [agent.update() for _ in range(4)]
    assert outs == [{}, {"critic_loss": 2.0, "updates": 1.0}, {}, {"critic_loss": 2.0, "updates": 1.0}]
    assert agent.update_credit == 0.0


# --- one gradient step, against Algorithm 1 written out --------------------------------------------

def _reference_step(agent: DDPG, batch: Batch) -> dict[str, float]:
    """Algorithm 1's update, spelled out on ``agent`` (a copy): critic, then actor, then targets."""
    gamma, tau = agent.cfg.gamma, agent.cfg.tau
    with torch.no_grad():
        next_q = agent.critic_target(batch.next_obs, agent.actor_target(batch.next_obs))
        y = batch.rewards + gamma * (1.0 - batch.terminated) * next_q
    q = agent.critic(batch.obs, batch.actions)
    critic_loss = ((q - y) ** 2).mean()
    agent.critic_opt.zero_grad()
    critic_loss.backward()
    agent.critic_opt.step()
    actor_loss = -agent.critic(batch.obs, agent.actor(batch.obs)).mean()
    agent.actor_opt.zero_grad()
    actor_loss.backward()
    agent.actor_opt.step()
    with torch.no_grad():
        for net, target in ((agent.critic, agent.critic_target), (agent.actor, agent.actor_target)):
            for p, t in zip(net.parameters(), target.parameters(), strict=True):
                t.copy_(tau * p + (1 - tau) * t)
    return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q_mean": q.mean().item()}


def test_gradient_steps_equal_algorithm_1_written_out():
    agent = _agent(gamma=0.8, tau=0.3, actor_lr=1e-2, critic_lr=1e-2)
    ref = copy.deepcopy(agent)
    for step in range(3):
        batch = _batch(seed=step)
        want = _reference_step(ref, batch)
        got = agent.gradient_step(batch)
        assert set(got) == {"critic_loss", "actor_loss", "q_mean"}
        for key, value in want.items():
            assert float(got[key]) == pytest.approx(value, rel=1e-5, abs=1e-6), key
            assert not got[key].requires_grad
        for name in ("actor", "critic", "actor_target", "critic_target"):
            for a, b in zip(getattr(agent, name).parameters(), getattr(ref, name).parameters(), strict=True):
                torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=f"{name} after step {step}")
    assert agent.n_updates == 3


def test_the_actor_step_leaves_the_critic_alone():
    agent = _agent(actor_lr=1e-2, critic_lr=1e-2)
    batch = _batch()
    critic_step = copy.deepcopy(agent)
    # what the critic is after its own step alone
    with torch.no_grad():
        y = batch.rewards + critic_step.cfg.gamma * (1 - batch.terminated) * critic_step.critic_target(
            batch.next_obs, critic_step.actor_target(batch.next_obs))
    loss = F.mse_loss(critic_step.critic(batch.obs, batch.actions), y)
    critic_step.critic_opt.zero_grad()
    loss.backward()
    critic_step.critic_opt.step()
    agent.gradient_step(batch)
    for a, b in zip(agent.critic.parameters(), critic_step.critic.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)
    assert all(p.requires_grad for p in agent.critic.parameters()), "frozen only during the actor step"


def test_bf16_forwards_still_give_float32_losses():
    agent = _agent(amp_bf16=True)
    out = agent.gradient_step(_batch())
    assert all(v.dtype == torch.float32 and torch.isfinite(v) for v in out.values())
    assert agent.deterministic({BOX_KEY: torch.zeros(1, 3)}).dtype == np.float32


# --- checkpoint ------------------------------------------------------------------------------------

def test_checkpoint_round_trip_restores_everything_and_leaves_the_state_untouched():
    agent = _agent(learning_starts=0, batch_size=4, updates_per_step=1.5)
    for i in range(6):
        agent.observe(_transition(i))
        agent.update()
    agent.noise.sample()
    state = copy.deepcopy(agent.state_dict())  # a saved checkpoint: not a view of the live agent
    assert set(state) == {"actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt",
                          "replay", "noise", "rng", "steps", "n_updates", "update_credit"}
    assert (state["steps"], state["n_updates"], state["update_credit"]) == (6, 4, 0.5)
    saved_opt = copy.deepcopy({k: state[k] for k in ("actor_opt", "critic_opt")})
    other = _agent(seed=5, learning_starts=0, batch_size=4, updates_per_step=1.5)
    other.load_state_dict(state)
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for a, b in zip(getattr(agent, name).parameters(), getattr(other, name).parameters(), strict=True):
            assert torch.equal(a, b), name
    assert (other.steps, other.n_updates, other.update_credit) == (6, 4, 0.5)
    assert np.array_equal(other.noise.sample(), agent.noise.sample())
    assert other.rng.random() == agent.rng.random()
    # the next update is the same on both (optimiser moments and replay sampler restored)
    other.observe(_transition(6))
    agent.observe(_transition(6))
    assert other.update() == agent.update()
    for a, b in zip(agent.actor.parameters(), other.actor.parameters(), strict=True):
        assert torch.equal(a, b)
    for opt, saved in saved_opt.items():  # loading copied the optimiser states: stepping left them untouched
        for k, v in saved["state"].items():
            for name, t in v.items():
                assert torch.equal(t, state[opt]["state"][k][name]), (opt, name)
    third = _agent(seed=6, learning_starts=0, batch_size=4, updates_per_step=1.5)
    third.load_state_dict({**state, "update_credit": 0.25})
    assert third.update_credit == 0.25
