"""Each actor-critic update goes the right way, on one fixed synthetic batch (no env).

* critics: repeated gradient steps shrink the TD loss;
* actors: one step raises the objective the actor climbs, judged with the critic as the step
  left it: Q(s, mu(s)) for DDPG, Q1(s, mu(s)) for TD3, E[min Q(s, a~) - alpha log pi(a~|s)]
  for SAC (same Gaussian draws before and after). A flipped actor-loss sign fails these;
* TD3: the target is min(Q1', Q2') at smoothed target actions, and the actor and targets move
  only every ``policy_delay`` critic steps;
* SAC: alpha falls while the entropy is above -action_dim and rises below it.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from gymnasium import spaces

from flipper_rl.agents.algorithms import td3 as td3_module
from flipper_rl.agents.algorithms.ddpg import DDPG, DDPGConfig
from flipper_rl.agents.algorithms.sac import SAC, SACConfig
from flipper_rl.agents.algorithms.td3 import TD3, TD3Config
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import BOX_KEY, ObsSpec

OBS_SPACE = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACTION_SPACE = spaces.Box(-1.0, 1.0, (2,), np.float32)
NET = NetConfig(hidden=(32, 32), vector_dim=16)
SHARED = NetConfig(hidden=(32, 32), vector_dim=16, twin_shared_encoder=True)
AGENTS = {
    "ddpg": lambda **kw: DDPG(DDPGConfig(network=NET, **kw), *_args()),
    "td3": lambda **kw: TD3(TD3Config(network=NET, **kw), *_args()),
    "sac": lambda **kw: SAC(SACConfig(network=NET, **kw), *_args()),
    # twin critics on one shared encoder (SB3's layout)
    "td3-shared": lambda **kw: TD3(TD3Config(network=SHARED, **kw), *_args()),
    "sac-shared": lambda **kw: SAC(SACConfig(network=SHARED, **kw), *_args()),
}


def _args():
    torch.manual_seed(0)
    return ObsSpec.from_space(OBS_SPACE), ACTION_SPACE, np.random.SeedSequence(0)


def _batch(n: int = 128) -> Batch:
    """Rewards from a fixed function of (s, a) with a state-dependent best action."""
    g = torch.Generator().manual_seed(1)
    obs = torch.rand(n, 3, generator=g) * 2 - 1
    actions = torch.rand(n, 2, generator=g) * 2 - 1
    rewards = 1.0 + obs[:, :1] - (actions[:, :1] - 0.5 * obs[:, 1:2]) ** 2 - (actions[:, 1:] + 0.3) ** 2
    next_obs = (obs + 0.1 * torch.randn(n, 3, generator=g)).clamp(-1, 1)
    terminated = (torch.rand(n, 1, generator=g) < 0.2).float()
    return Batch({BOX_KEY: obs}, actions, rewards, {BOX_KEY: next_obs}, terminated)


def _qs(critic, obs, actions) -> tuple[torch.Tensor, ...]:
    out = critic(obs, actions)
    return out if isinstance(out, tuple) else (out,)


def _fit_critic(agent, batch: Batch, steps: int = 300) -> None:
    """Regress the critic(s) on the immediate reward so Q has a real action gradient (own Adam)."""
    opt = torch.optim.Adam(agent.critic.parameters(), lr=1e-2)
    for _ in range(steps):
        loss = sum(((q - batch.rewards) ** 2).mean() for q in _qs(agent.critic, batch.obs, batch.actions))
        opt.zero_grad()
        loss.backward()
        opt.step()


@pytest.mark.parametrize("algo", list(AGENTS))
def test_critic_loss_falls_on_a_fixed_batch(algo):
    agent = AGENTS[algo](critic_lr=3e-3, gamma=0.5)
    batch = _batch()
    losses = [float(agent.gradient_step(batch)["critic_loss"]) for _ in range(50)]
    assert losses[-1] < 0.5 * losses[0], losses[::10]


@pytest.mark.parametrize("algo", ["ddpg", "td3", "td3-shared"])
def test_one_actor_step_raises_q(algo):
    agent = AGENTS[algo](gamma=0.5, **({"policy_delay": 1} if algo.startswith("td3") else {}))
    batch = _batch()
    _fit_critic(agent, batch)
    old = copy.deepcopy(agent.actor)
    agent.gradient_step(batch)
    q = agent.critic.q1 if algo.startswith("td3") else agent.critic  # what the actor maximises, post-step
    with torch.no_grad():
        before = q(batch.obs, old(batch.obs)).mean()
        after = q(batch.obs, agent.actor(batch.obs)).mean()
    assert after > before, (float(before), float(after))


@pytest.mark.parametrize("algo", ["sac", "sac-shared"])
def test_one_sac_actor_step_raises_the_soft_objective(algo):
    agent = AGENTS[algo](gamma=0.5)
    batch = _batch()
    _fit_critic(agent, batch)
    old, alpha = copy.deepcopy(agent.actor), agent.alpha  # (before the patch below, which a copy would share)
    draws = []  # generator state before each policy sample, to replay the actor step's Gaussian draws
    sample = agent.actor.sample

    def recording(obs, generator=None):
        draws.append((obs, generator.get_state()))
        return sample(obs, generator)

    agent.actor.sample = recording
    agent.gradient_step(batch)
    state = next(s for obs, s in draws if obs is batch.obs)  # the actor loss's draw (not the target's)

    def objective(actor) -> float:
        with torch.no_grad():
            a, logp = actor.sample(batch.obs, torch.Generator().set_state(state))
            return float((agent.critic.min_q(batch.obs, a) - alpha * logp).mean())

    assert objective(agent.actor) > objective(old)


def test_td3_target_is_min_of_twin_targets_at_smoothed_actions(monkeypatch):
    agent = AGENTS["td3"](gamma=0.9)
    batch = _batch()
    target = agent.critic_target
    with torch.no_grad():  # shift Q2' so that each of Q1', Q2' is the smaller one on about half the batch
        mu = agent.actor_target(batch.next_obs)
        gap = (target.q1(batch.next_obs, mu) - target.q2(batch.next_obs, mu)).median()
        target.q2.out.bias += gap
    seen = {}
    real = td3_module.td_target

    def spy(rewards, terminated, next_q, gamma):
        seen["next_q"] = next_q.clone()
        return real(rewards, terminated, next_q, gamma)

    monkeypatch.setattr(td3_module, "td_target", spy)
    gen_state = agent.smooth_gen.get_state()
    agent.gradient_step(batch)
    agent.smooth_gen.set_state(gen_state)  # replay the step's smoothing noise
    with torch.no_grad():  # (policy_delay 2: the first step moved neither the target actor nor Q1', Q2')
        a = agent.target_actions(batch.next_obs)
        q1, q2 = target.q1(batch.next_obs, a), target.q2(batch.next_obs, a)
    assert not torch.equal(a, mu)  # smoothed
    torch.testing.assert_close(seen["next_q"], torch.minimum(q1, q2), rtol=0, atol=0)
    assert (q1 < q2).any() and (q2 < q1).any()  # both branches of the min were exercised


def test_td3_smoothing_noise_is_clipped_and_actions_stay_in_range():
    agent = AGENTS["td3"](target_noise_std=10.0, target_noise_clip=0.3)
    obs = _batch().next_obs
    with torch.no_grad():
        mu = agent.actor_target(obs)
        a = agent.target_actions(obs)
    assert (a - mu).abs().max() <= 0.3 + 1e-6 and a.abs().max() <= 1.0
    assert (a - mu).abs().min() > 0  # noise is on


def test_td3_actor_and_targets_move_only_every_policy_delay_steps():
    agent = AGENTS["td3"](policy_delay=3)
    batch = _batch()

    def snap(net):
        return [p.detach().clone() for p in net.parameters()]

    def moved(net, before) -> bool:
        return any(not torch.equal(p, b) for p, b in zip(net.parameters(), before, strict=True))

    pattern = []
    for _ in range(7):
        nets = (agent.actor, agent.actor_target, agent.critic_target, agent.critic)
        before = [snap(n) for n in nets]
        metrics = agent.gradient_step(batch)
        flags = [moved(n, b) for n, b in zip(nets, before, strict=True)]
        assert flags[3], "the critics learn every step"
        assert flags[0] == flags[1] == flags[2] == ("actor_loss" in metrics)
        pattern.append(flags[0])
    assert pattern == [False, False, True, False, False, True, False]


@pytest.mark.parametrize(("log_std_bias", "direction"), [(0.0, -1), (-20.0, +1)])
def test_sac_alpha_moves_toward_the_target_entropy(log_std_bias, direction):
    # bias 0: log sigma mid-range, entropy ~ -0.2 > target -2 (alpha must fall);
    # bias -20: log sigma = LOG_STD_MIN (-5), entropy ~ -7 < -2 (alpha must rise)
    agent = AGENTS["sac"](initial_alpha=0.5)
    with torch.no_grad():
        agent.actor.log_std.weight.zero_()
        agent.actor.log_std.bias.fill_(log_std_bias)
    batch = _batch()
    entropy = float(agent.gradient_step(batch)["entropy"])
    assert (entropy - agent.target_entropy) * direction < 0
    alphas = [0.5, agent.alpha]
    for _ in range(3):
        agent.gradient_step(batch)
        alphas.append(agent.alpha)
    assert all(np.sign(b - a) == direction for a, b in zip(alphas, alphas[1:], strict=False)), alphas


def test_sac_without_autotune_keeps_alpha():
    agent = AGENTS["sac"](initial_alpha=0.3, autotune=False)
    for _ in range(3):
        metrics = agent.gradient_step(_batch())
    assert agent.alpha == pytest.approx(0.3) and "alpha_loss" not in metrics
