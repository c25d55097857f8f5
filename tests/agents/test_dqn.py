"""DQN: double / dueling targets, the update direction, epsilon, the greedy policy, learning CartPole."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from flipper_rl.agents.algorithms.dqn import DQN, DQNConfig
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import BOX_KEY, ObsSpec
from flipper_rl.agents.policies.actor import Policy, PolicyController, load_policy
from flipper_rl.agents.policies.discrete import DiscretePolicy, build_q_network
from flipper_rl.control.evaluation import evaluate
from flipper_rl.storage import save_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.run import train

OBS_SPACE = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACTIONS = spaces.Discrete(4)
NET = NetConfig(hidden=(32, 32), vector_dim=16)
SPEC = ObsSpec.from_space(OBS_SPACE)


def _agent(**kw) -> DQN:
    torch.manual_seed(0)
    return DQN(DQNConfig(network=NET, **kw), SPEC, ACTIONS, np.random.SeedSequence(0))


def _batch(n: int = 128) -> Batch:
    """Reward 1 for action 2, 0 otherwise; a terminal after every step (so Q* = the reward)."""
    g = torch.Generator().manual_seed(1)
    obs = torch.rand(n, 3, generator=g) * 2 - 1
    actions = torch.randint(0, 4, (n, 1), generator=g).float()
    rewards = (actions == 2).float()
    return Batch({BOX_KEY: obs}, actions, rewards, {BOX_KEY: obs.clone()}, torch.ones(n, 1))


def test_the_td_loss_falls_and_the_greedy_action_is_the_rewarded_one():
    agent, batch = _agent(lr=3e-3), _batch()
    first = float(agent.gradient_step(batch)["td_loss"])
    for _ in range(300):
        last = float(agent.gradient_step(batch)["td_loss"])
    assert last < 0.1 * first
    q = agent.q(batch.obs).detach()
    assert (q.argmax(dim=1) == 2).all()
    assert q[:, 2].mean() == pytest.approx(1.0, abs=0.1) and q[:, 0].abs().mean() < 0.1
    policy = agent.policy()
    assert policy(batch.obs[BOX_KEY][0].numpy()) == 2


def test_double_q_lets_the_online_network_choose_and_the_target_value_it():
    agent = _agent()
    batch = _batch(16)
    batch = Batch(batch.obs, batch.actions, batch.rewards, batch.next_obs, torch.zeros(16, 1))
    with torch.no_grad():  # make the two networks disagree: the online one prefers action 3
        agent.q.advantage.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 5.0]))
        agent.q_target.advantage.bias.copy_(torch.tensor([0.0, 5.0, 0.0, 0.0]))
    target_q = agent.q_target(batch.next_obs).detach()
    assert torch.allclose(agent.target_values(batch), target_q[:, 3:4])
    plain = _agent(double=False)
    plain.q_target.load_state_dict(agent.q_target.state_dict())
    assert torch.allclose(plain.target_values(batch), target_q.max(dim=1, keepdim=True).values)


def test_the_dueling_head_is_value_plus_centred_advantage():
    q = build_q_network(SPEC, 4, NET, dueling=True)
    obs = {BOX_KEY: torch.rand(5, 3)}
    h = q.trunk(q.encoder(obs))
    a, v = q.advantage(h), q.value(h)
    assert torch.allclose(q(obs), v + a - a.mean(dim=1, keepdim=True))
    assert build_q_network(SPEC, 4, NET, dueling=False).value is None


def test_the_target_moves_only_every_target_update_every_steps():
    agent, batch = _agent(target_update_every=3), _batch()
    before = [p.clone() for p in agent.q_target.parameters()]
    agent.gradient_step(batch)
    agent.gradient_step(batch)
    assert all(torch.equal(a, b) for a, b in zip(before, agent.q_target.parameters(), strict=True))
    agent.gradient_step(batch)
    assert all(torch.equal(a, b) for a, b in zip(agent.q.parameters(), agent.q_target.parameters(), strict=True))


def test_epsilon_falls_linearly_and_exploration_is_seeded():
    agent = _agent(eps_start=1.0, eps_end=0.1, eps_decay_steps=100)
    assert agent.epsilon == 1.0
    agent.steps = 50
    assert agent.epsilon == pytest.approx(0.55)
    agent.steps = 500
    assert agent.epsilon == pytest.approx(0.1)
    a, b = _agent(), _agent()
    obs = np.zeros(3, np.float32)
    assert [a.act(obs)[0] for _ in range(20)] == [b.act(obs)[0] for _ in range(20)]
    assert {float(a.act(obs)[0]) for _ in range(200)} == {0.0, 1.0, 2.0, 3.0}


def test_the_greedy_policy_saves_and_loads(tmp_path):
    agent = _agent()
    policy = agent.policy()
    save_checkpoint(tmp_path / "p.pt", {"kind": "policy", "policy": policy.to_payload()})
    loaded = load_policy(tmp_path / "p.pt")
    assert isinstance(loaded, DiscretePolicy) and not isinstance(loaded, Policy)
    for obs in np.random.default_rng(0).uniform(-1, 1, (10, 3)).astype(np.float32):
        assert loaded(obs) == policy(obs)
    loaded.check_spaces(OBS_SPACE, ACTIONS, "here")
    with pytest.raises(ValueError, match="Discrete"):
        loaded.check_spaces(OBS_SPACE, spaces.Discrete(9), "there")


def test_a_continuous_action_space_is_refused():
    with pytest.raises(ValueError, match="Discrete"):
        DQN(DQNConfig(network=NET), SPEC, spaces.Box(-1, 1, (2,)), np.random.SeedSequence(0))


@pytest.mark.slow
def test_dqn_learns_cartpole(tmp_path):
    cfg = make_config(None, "dqn", overrides=dict(
        env_id="CartPole-v1", total_steps=30_000, eval_every=5000, eval_episodes=5, seed=0, torch_threads=1,
        hidden=(64, 64), vector_dim=64, lr=5e-4, learning_starts=1000, updates_per_step=0.25,
        target_update_every=125, eps_decay_steps=10_000, gamma=0.99, batch_size=64, buffer_size=30_000))
    train(cfg, tmp_path, progress=False)
    controller = PolicyController(load_policy(tmp_path))
    result, _ = evaluate(lambda s: controller, 10, 777, progress=False, env_id="CartPole-v1")
    assert result["mean_return"] > 150, result


def test_a_policy_of_the_discrete_stairs_env_is_checked_with_its_env_arguments():
    """The sweep's final evaluation refused a DQN trained with proprioception: the env check dropped
    the env arguments of every flipper env but the two continuous ones."""
    import gymnasium as gym

    import flipper_rl  # noqa: F401  (registers the envs)
    from flipper_rl.agents.policies.load import check_env_for

    env_id = "flipper_rl/FlipperStairsDiscrete-v0"
    env = gym.make(env_id, proprioception=True)
    agent = DQN(DQNConfig(network=NetConfig(conv_filters=(4, 8), hidden=(16,), vector_dim=8)),
                ObsSpec.from_space(env.observation_space), env.action_space, np.random.SeedSequence(0), env_id)
    env.close()
    check_env_for(agent.policy(), env_id, {"proprioception": True})
    with pytest.raises(ValueError, match="observations"):
        check_env_for(agent.policy(), env_id, {})
