"""TD3 fine-tuning from a trained policy: the start, the critic warm-up, the TD3+BC anchor."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from flipper_rl.agents.algorithms.td3 import TD3, TD3Config
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import BOX_KEY, ObsSpec
from flipper_rl.storage import save_checkpoint

OBS_SPACE = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACTION_SPACE = spaces.Box(-1.0, 1.0, (2,), np.float32)
NET = NetConfig(hidden=(32, 32), vector_dim=16)
SPEC = ObsSpec.from_space(OBS_SPACE)


def _batch(n: int = 128) -> Batch:
    """The best action is far from what a fresh actor does: (1, -1) everywhere."""
    g = torch.Generator().manual_seed(1)
    obs = torch.rand(n, 3, generator=g) * 2 - 1
    actions = torch.rand(n, 2, generator=g) * 2 - 1
    rewards = -((actions[:, :1] - 1.0) ** 2) - (actions[:, 1:] + 1.0) ** 2
    next_obs = (obs + 0.1 * torch.randn(n, 3, generator=g)).clamp(-1, 1)
    return Batch({BOX_KEY: obs}, actions, rewards, {BOX_KEY: next_obs}, torch.ones(n, 1))


@pytest.fixture
def start(tmp_path):
    """A saved policy (a fresh TD3 actor) and its path."""
    torch.manual_seed(3)
    agent = TD3(TD3Config(network=NET), SPEC, ACTION_SPACE, np.random.SeedSequence(3))
    path = tmp_path / "start.pt"
    save_checkpoint(path, {"kind": "policy", "policy": agent.policy().to_payload()})
    return agent, path


def _agent(path, **kw) -> TD3:
    torch.manual_seed(0)
    return TD3(TD3Config(network=NetConfig(hidden=(64, 64), vector_dim=8), init_policy=str(path), **kw),
               SPEC, ACTION_SPACE, np.random.SeedSequence(0))


def _actions(agent: TD3, obs: dict) -> torch.Tensor:
    with torch.no_grad():
        return agent.actor(obs)


def test_init_policy_starts_from_the_saved_actor(start):
    original, path = start
    agent = _agent(path)
    obs = _batch().obs
    assert torch.equal(_actions(agent, obs), _actions(original, obs))
    assert torch.equal(_actions(agent, obs), agent.actor_target(obs))
    # The deployed policy keeps the start's architecture, not the config's network.
    assert agent.policy().network == NET


def test_the_actor_waits_for_the_critic_warm_up(start):
    _, path = start
    agent = _agent(path, policy_delay=1, actor_delay_updates=4)
    batch, obs = _batch(), _batch().obs
    before = _actions(agent, obs)
    for _ in range(4):
        assert "actor_loss" not in agent.gradient_step(batch)
    assert torch.equal(_actions(agent, obs), before)
    assert "actor_loss" in agent.gradient_step(batch)
    assert not torch.equal(_actions(agent, obs), before)


def _moved(path, bc_alpha: float, **kw) -> float:
    agent = _agent(path, policy_delay=1, actor_delay_updates=200, bc_alpha=bc_alpha, actor_lr=1e-3, **kw)
    batch = _batch()
    for _ in range(260):  # 200 critic-only steps, then 60 with the actor
        agent.gradient_step(batch)
    return float((_actions(agent, batch.obs) - agent.anchor(batch.obs)).abs().mean())


def test_the_bc_term_holds_the_actor_near_its_start(start):
    _, path = start
    near, far = _moved(path, bc_alpha=1e-3), _moved(path, bc_alpha=100.0)
    assert near < 0.05 < far


def test_bc_is_logged_and_the_anchor_stays_frozen(start):
    original, path = start
    agent = _agent(path, policy_delay=1, bc_alpha=1.0)
    metrics = agent.gradient_step(_batch())
    assert "bc_loss" in metrics
    obs = _batch().obs
    assert torch.equal(agent.anchor(obs), _actions(original, obs))


def test_the_q_filter_imitates_only_where_the_critic_prefers_the_teacher(start):
    _, path = start
    batch = _batch()
    # at the start the actor is the teacher: nothing is imitated
    fresh = _agent(path, policy_delay=1, bc_alpha=1.0, bc_q_filter=True)
    assert float(fresh.gradient_step(batch)["bc_kept"]) == 0.0
    # an actor moved off the teacher, and a critic that (at this learning rate) stays as it is
    agent = _agent(path, policy_delay=1, bc_alpha=1.0, bc_q_filter=True, critic_lr=1e-12)
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())))
        mu, pi0 = agent.actor(batch.obs), agent.anchor(batch.obs)
        prefers_teacher = (agent.critic.min_q(batch.obs, pi0) > agent.critic.min_q(batch.obs, mu)).float()
        expected = (((mu - pi0) ** 2).mean(-1, keepdim=True) * prefers_teacher).mean()
    metrics = agent.gradient_step(batch)
    assert 0.0 < float(prefers_teacher.mean()) < 1.0  # some samples each way
    assert float(metrics["bc_kept"]) == pytest.approx(float(prefers_teacher.mean()))
    assert float(metrics["bc_loss"]) == pytest.approx(float(expected), rel=1e-4)


def test_the_q_filter_lets_the_actor_leave_the_teacher_further(start):
    _, path = start
    plain = _moved(path, bc_alpha=0.5)
    filtered = _moved(path, bc_alpha=0.5, bc_q_filter=True)
    assert filtered > plain


@pytest.mark.parametrize("kw, message", [
    (dict(bc_alpha=1.0), "bc_alpha=1.0 needs init_policy"),
    (dict(bc_q_filter=True), "bc_q_filter=True needs bc_alpha"),
    (dict(init_policy="no/such/run"), "init_policy='no/such/run'"),
    (dict(init_policy="pretrained-nothing"), "init_policy='pretrained-nothing'"),
])
def test_bad_fine_tuning_settings_are_refused_by_name(kw, message):
    with pytest.raises(ValueError, match=message):
        TD3(TD3Config(network=NET, **kw), SPEC, ACTION_SPACE, np.random.SeedSequence(0))


def test_a_start_policy_for_other_observations_is_refused(start):
    _, path = start
    other = ObsSpec.from_space(spaces.Box(-1.0, 1.0, (5,), np.float32))
    with pytest.raises(ValueError, match="init_policy"):
        TD3(TD3Config(network=NET, init_policy=str(path)), other, ACTION_SPACE, np.random.SeedSequence(0))
