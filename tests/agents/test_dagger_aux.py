"""The auxiliary privileged-state head of behaviour cloning (``AuxTarget``, ``DAggerConfig.aux_privileged_weight``):
the student's features learn to predict what the expert reads, in training only."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn

from flipper_rl.agents.algorithms.dagger import DAgger, DAggerConfig
from flipper_rl.agents.imitation import AuxTarget, DemoDataset, bc_epoch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import build_actor
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.protocol import Transition

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py
TINY = NetConfig(hidden=(16,), conv_filters=(2,), vector_dim=16)


def _dataset(n: int = 256, seed: int = 0) -> tuple[ObsSpec, DemoDataset]:
    """Samples whose privileged vector is a fixed linear map of the IMU (learnable from what the actor reads),
    offset and scaled far from unit variance, so that only a standardised target gives a loss near 1 at start."""
    env = gym.make(SYNTH_ID, episode_len=10, privileged=True)
    spec = ObsSpec.from_space(env.observation_space)
    data = DemoDataset(spec, 2, capacity=n)
    rng = np.random.default_rng(seed)
    mix = rng.normal(size=(5, 6))
    obs, _ = env.reset(seed=seed)
    for _ in range(n):
        imu = rng.normal(size=6).astype(np.float32)
        data.add({**obs, "imu": imu, "privileged": (40.0 + 7.0 * mix @ imu).astype(np.float32)},
                 np.zeros(2, np.float32))
    return spec, data


def _aux(actor, spec: ObsSpec, weight: float = 1.0) -> AuxTarget:
    return AuxTarget(nn.Linear(actor.encoder.features_dim, 5), "privileged", weight)


def test_the_head_learns_the_standardised_privileged_state_from_the_actors_features():
    torch.manual_seed(0)
    spec, data = _dataset()
    actor = build_actor(spec, 2, TINY)
    aux = _aux(actor, spec)
    opt = torch.optim.Adam([*actor.parameters(), *aux.head.parameters()], lr=3e-3)
    rng = np.random.default_rng(0)
    bc_epoch(actor, opt, data, 32, rng, aux=aux)
    first = aux.last_loss
    assert 0.3 < first < 5.0  # standardised units: about 1 before learning (40 +- 7 would be ~1,600)
    for _ in range(40):
        bc_epoch(actor, opt, data, 32, rng, aux=aux)
    assert aux.last_loss < first / 5


def test_the_aux_loss_reaches_the_encoder_and_not_the_returned_action_loss():
    spec, data = _dataset(64)
    results = {}
    for weight in (0.0, 10.0):
        torch.manual_seed(1)
        actor = build_actor(spec, 2, TINY)
        aux = _aux(actor, spec, weight)
        opt = torch.optim.SGD([*actor.parameters(), *aux.head.parameters()], lr=1e-2)
        loss = bc_epoch(actor, opt, data, 64, np.random.default_rng(0), aux=aux)
        results[weight] = (loss, [p.detach().clone() for p in actor.encoder.parameters()])
    (loss0, enc0), (loss10, enc10) = results[0.0], results[10.0]
    assert loss0 == pytest.approx(loss10, rel=1e-6)  # one batch: the same action error before the step
    assert any(not torch.equal(a, b) for a, b in zip(enc0, enc10, strict=True))  # aux moved the encoder


def test_aux_needs_the_privileged_observation_and_names_the_field():
    env = gym.make(SYNTH_ID, episode_len=10)
    with pytest.raises(ValueError, match=r"aux_privileged_weight=0\.5 needs the 'privileged' observation: make "
                                         r"the env with privileged=True"):
        DAgger(DAggerConfig(network=TINY, aux_privileged_weight=0.5), ObsSpec.from_space(env.observation_space),
               env.action_space, np.random.SeedSequence(0), SYNTH_ID, expert=_ZeroExpert())
    with pytest.raises(ValueError, match="aux_privileged_weight"):
        DAggerConfig(aux_privileged_weight=-1.0)


class _ZeroExpert:
    def reset(self, seed=None):
        pass

    def act(self, obs, env=None):
        return np.zeros(2, np.float32)


def _round(weight: float, seed: int = 0) -> DAgger:
    env = gym.make(SYNTH_ID, episode_len=6, privileged=True)
    torch.manual_seed(seed)
    agent = DAgger(DAggerConfig(network=TINY, aux_privileged_weight=weight, episodes_per_iteration=1,
                                epochs_per_iteration=2, batch_size=4),
                   ObsSpec.from_space(env.observation_space), env.action_space, np.random.SeedSequence(seed),
                   SYNTH_ID, expert=_ZeroExpert())
    obs, _ = env.reset(seed=seed)
    for _ in range(6):
        action = agent.act(obs, env.unwrapped)
        nxt, reward, terminated, truncated, info = env.step(action)
        agent.observe(Transition(obs, action, reward, nxt, terminated, truncated, info))
        obs = nxt
    return agent


def test_a_round_reports_the_aux_loss_and_the_checkpoint_restores_the_head():
    agent = _round(1.0)
    stats = agent.update()
    assert np.isfinite(stats["aux_loss"]) and set(stats) == {"bc_loss", "dataset_size", "beta", "round", "aux_loss"}
    state = agent.state_dict()
    other = _round(1.0, seed=3)
    assert not torch.equal(other.aux.head.weight, agent.aux.head.weight)
    other.load_state_dict(state)
    assert torch.equal(other.aux.head.weight, agent.aux.head.weight)
    assert "privileged" not in [k.name for k in agent.policy().spec.keys]  # the policy is the actor alone


def test_without_the_weight_there_is_no_head_in_the_run_or_its_checkpoint():
    agent = _round(0.0)
    assert agent.aux is None and "aux_loss" not in agent.update() and "aux_head" not in agent.state_dict()
    assert sum(p.numel() for g in agent.optimizer.param_groups for p in g["params"]) == sum(
        p.numel() for p in agent.actor.parameters())
