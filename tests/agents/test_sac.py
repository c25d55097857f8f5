"""SAC: the squashed Gaussian's log density, the deterministic policy as a plain Actor, bit-exact resume,
Dict (conv) observations, learning."""

from __future__ import annotations

import csv

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from state_compare import assert_state_equal
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from flipper_rl.agents.algorithms.sac import SAC, SACConfig
from flipper_rl.agents.heads import LOG_STD_MAX, LOG_STD_MIN, SquashedGaussianActor
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import Actor, build_actor
from flipper_rl.agents.obs import BOX_KEY, PRIVILEGED_KEY, ObsSpec
from flipper_rl.agents.policies.actor import Policy, PolicyController, load_policy
from flipper_rl.control.evaluation import evaluate
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py
SPEC = ObsSpec.from_space(spaces.Box(-1.0, 1.0, (3,), np.float32))
NET = NetConfig(hidden=(32, 32), vector_dim=16)


def _pendulum(**overrides):
    values = dict(env_id="Pendulum-v1", total_steps=400, learning_starts=100, eval_every=200, eval_episodes=1,
                  checkpoint_every=200, log_every=100, hidden=(32, 32), vector_dim=16, buffer_size=1000,
                  torch_threads=1)
    return make_config(algo="sac", overrides={**values, **overrides})


def _synth(**overrides):
    values = dict(env_id=SYNTH_ID, env_kwargs={"episode_len": 30, "terminate_prob": 0.02}, total_steps=120,
                  learning_starts=40, batch_size=16, eval_every=60, eval_episodes=1, checkpoint_every=30,
                  log_every=20, conv_filters=(4, 8), hidden=(32,), vector_dim=8, buffer_size=300, torch_threads=1)
    return make_config(algo="sac", overrides={**values, **overrides})


def _rows(run) -> list[tuple[int, str, str]]:
    with open(run / "metrics.csv", newline="") as f:
        return [(int(r[0]), r[1], r[2]) for r in list(csv.reader(f))[1:] if not r[1].startswith("perf/")]


def _obs(n: int = 256) -> dict[str, torch.Tensor]:
    return {BOX_KEY: torch.rand(n, 3, generator=torch.Generator().manual_seed(3)) * 2 - 1}


def test_log_prob_is_the_tanh_gaussian_density():
    torch.manual_seed(0)
    actor = SquashedGaussianActor(SPEC, 2, NET)
    with torch.no_grad():  # spread the means and sigmas so the tanh correction matters
        actor.mean_actor.out.weight.normal_(0, 2.0)
        actor.log_std.weight.normal_(0, 1.0)
        obs = _obs()
        action, logp = actor.sample(obs, torch.Generator().manual_seed(5))
        mean, log_std = actor.distribution(obs)
        dist = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform(cache_size=1)])
        u = mean + log_std.exp() * torch.randn(mean.shape, generator=torch.Generator().manual_seed(5))
        torch.testing.assert_close(action, torch.tanh(u))
        torch.testing.assert_close(logp, dist.log_prob(torch.tanh(u)).sum(1, keepdim=True), rtol=1e-4, atol=1e-3)
    assert LOG_STD_MIN <= float(log_std.min()) and float(log_std.max()) <= LOG_STD_MAX
    assert logp.shape == (256, 1) and torch.isfinite(logp).all()


def test_deterministic_policy_is_a_plain_actor_that_round_trips():
    torch.manual_seed(0)
    agent = SAC(SACConfig(network=NET), SPEC, spaces.Box(-2.0, 2.0, (2,), np.float32), np.random.SeedSequence(0))
    with torch.no_grad():
        agent.actor.mean_actor.out.weight.normal_(0, 1.0)  # away from the near-zero initial actions
    policy = agent.policy()
    assert type(policy.actor) is Actor and policy.algo == "sac"
    assert policy.actor.state_dict().keys() == build_actor(SPEC, 2, NET).state_dict().keys()
    obs = _obs(8)
    mean, _ = agent.actor.distribution(obs)
    with torch.no_grad():
        torch.testing.assert_close(agent.actor(obs), torch.tanh(mean))  # deterministic = tanh(mean)
    loaded = Policy.from_payload({"policy": policy.to_payload()})
    x = obs[BOX_KEY][0].numpy()
    np.testing.assert_array_equal(loaded(x), policy(x))
    np.testing.assert_allclose(policy(x), 2.0 * agent.deterministic({BOX_KEY: obs[BOX_KEY][:1]}), rtol=1e-6)
    first = agent.act(x)  # during warm-up: uniform; after it: samples of pi, not its mean
    agent.steps = agent.cfg.learning_starts
    samples = np.stack([agent.act(x) for _ in range(50)])
    assert first.shape == (2,) and samples.std(axis=0).min() > 0.01 and np.abs(samples).max() < 1


def test_resume_equals_uninterrupted_pendulum(tmp_path):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(_pendulum(total_steps=600), straight, progress=False)
    train(_pendulum(total_steps=400), split, progress=False)
    assert load_checkpoint(split / "last.pt", require=("agent",))["run"]["step"] == 400
    train(_pendulum(total_steps=600), split, resume=True, progress=False)
    a, b = (load_checkpoint(run / "last.pt", require=("agent",)) for run in (split, straight))
    assert_state_equal(a["agent"], b["agent"], "agent")  # networks, target, optimisers, alpha, replay, RNGs
    for key in ("step", "episode", "updates", "best_key", "next_eval", "next_checkpoint"):
        assert a["run"][key] == b["run"][key], key
    assert a["rng"] == b["rng"] and torch.equal(a["torch_rng"], b["torch_rng"])
    assert a["agent"]["n_updates"] == 501 and float(a["agent"]["log_alpha"]) != 0.0  # alpha was tuned
    assert _rows(split) == _rows(straight)


def test_dict_observation_run_and_deployed_policy(tmp_path):
    summary = train(_synth(), tmp_path, progress=False)
    assert summary["steps"] == 120 and summary["updates"] == 120 - 40 + 1
    metrics = read_metrics(tmp_path)
    assert {"train/critic_loss", "train/actor_loss", "train/alpha", "train/entropy", "eval/return"} <= set(metrics)
    assert np.all(np.isfinite(metrics["train/critic_loss"][1]))
    policy = load_policy(tmp_path)
    assert policy.algo == "sac" and isinstance(policy.actor, Actor)
    obs, _ = gym.make(SYNTH_ID, episode_len=30).reset(seed=0)
    action = policy(obs)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1)


def test_asymmetric_critics_see_privileged_state_and_the_policy_does_not(tmp_path):
    cfg = _synth(env_kwargs={"episode_len": 30, "privileged": True}, asymmetric_critic=True, total_steps=60)
    train(cfg, tmp_path, progress=False)
    critic = load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]["critic"]
    for q in ("q1", "q2"):
        assert any(k.startswith(f"{q}.encoder.branches.{PRIVILEGED_KEY}.") for k in critic), q
    policy = load_policy(tmp_path)
    assert PRIVILEGED_KEY not in {k.name for k in policy.spec.keys}
    plain = gym.make(SYNTH_ID)  # deploys where no privileged state exists
    policy.check_spaces(plain.observation_space, plain.action_space, "plain")
    assert policy(plain.reset(seed=0)[0]).shape == (2,)


@pytest.mark.slow
def test_sac_learns_pendulum(tmp_path):
    # SAC defaults with a smaller trunk (64, 64) for speed
    cfg = make_config(algo="sac", overrides=dict(env_id="Pendulum-v1", total_steps=8000, eval_every=1000,
                                                 eval_episodes=5, seed=0, hidden=(64, 64), vector_dim=32,
                                                 torch_threads=1))
    train(cfg, tmp_path, progress=False)
    controller = PolicyController(load_policy(tmp_path))
    result, _ = evaluate(lambda s: controller, 10, 12345, progress=False, env_id="Pendulum-v1")
    assert result["mean_return"] > -250, result
