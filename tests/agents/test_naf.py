"""NAF: the quadratic advantage, its maximum at mu, the update direction, learning Pendulum."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from flipper_rl.agents.algorithms.naf import NAF, NAFConfig, naf_q
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import BOX_KEY, ObsSpec
from flipper_rl.agents.policies.actor import PolicyController, load_policy
from flipper_rl.control.evaluation import evaluate
from flipper_rl.training.config import make_config
from flipper_rl.training.run import train

OBS_SPACE = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACTION_SPACE = spaces.Box(-1.0, 1.0, (2,), np.float32)
NET = NetConfig(hidden=(32, 32), vector_dim=16)


def _agent(**kw) -> NAF:
    torch.manual_seed(0)
    return NAF(NAFConfig(network=NET, **kw), ObsSpec.from_space(OBS_SPACE), ACTION_SPACE, np.random.SeedSequence(0))


def test_q_is_v_minus_the_quadratic_and_peaks_at_mu():
    g = torch.Generator().manual_seed(0)
    value, mu, a = torch.randn(6, 1, generator=g), torch.rand(6, 2, generator=g), torch.rand(6, 2, generator=g)
    L = torch.tril(torch.randn(6, 2, 2, generator=g))
    P = L @ L.transpose(1, 2)
    d = (a - mu).unsqueeze(2)
    expected = value - 0.5 * (d.transpose(1, 2) @ P @ d).squeeze(2)
    assert torch.allclose(naf_q(value, L, mu, a), expected, atol=1e-6)
    assert torch.allclose(naf_q(value, L, mu, mu), value)
    assert (naf_q(value, L, mu, a) <= value + 1e-6).all()


def test_the_factor_has_a_positive_diagonal_and_zeros_above_it():
    agent = _agent()
    _, L = agent.head({BOX_KEY: torch.rand(8, 3)})
    assert (torch.diagonal(L, dim1=1, dim2=2) > 0).all()
    assert (L[:, 0, 1] == 0).all()


def _batch(n: int = 256) -> Batch:
    """Terminal steps with reward -(a - target)^2: the best action is target = (0.5, -0.3)."""
    g = torch.Generator().manual_seed(1)
    obs = torch.rand(n, 3, generator=g) * 2 - 1
    actions = torch.rand(n, 2, generator=g) * 2 - 1
    rewards = -((actions - torch.tensor([0.5, -0.3])) ** 2).sum(dim=1, keepdim=True)
    return Batch({BOX_KEY: obs}, actions, rewards, {BOX_KEY: obs.clone()}, torch.ones(n, 1))


def test_an_update_fits_q_and_moves_mu_to_the_best_action():
    agent, batch = _agent(lr=3e-3), _batch()
    first = float(agent.gradient_step(batch)["critic_loss"])
    for _ in range(400):
        last = float(agent.gradient_step(batch)["critic_loss"])
    assert last < 0.05 * first
    mu = agent.actor(batch.obs).detach().mean(dim=0)
    assert mu.tolist() == pytest.approx([0.5, -0.3], abs=0.1)


def test_the_target_value_head_trails_the_online_one():
    agent, batch = _agent(tau=0.5), _batch()
    agent.gradient_step(batch)
    online = [p for p in agent.head.parameters()]
    target = [p for p in agent.head_target.parameters()]
    assert not all(torch.equal(a, b) for a, b in zip(online, target, strict=True))
    assert not any(p.requires_grad for p in target)


@pytest.mark.slow
def test_naf_learns_pendulum(tmp_path):
    cfg = make_config(None, "naf", overrides=dict(env_id="Pendulum-v1", total_steps=12_000, eval_every=2000,
                                                  eval_episodes=5, seed=0, torch_threads=1, hidden=(64, 64),
                                                  vector_dim=64, lr=1e-3, learning_starts=1000))
    train(cfg, tmp_path, progress=False)
    controller = PolicyController(load_policy(tmp_path))
    result, _ = evaluate(lambda s: controller, 10, 12345, progress=False, env_id="Pendulum-v1")
    assert result["mean_return"] > -400, result
