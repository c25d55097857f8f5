"""The run skeleton: outputs, logged keys (the same for every algorithm), Dict observations,
acting == training inputs, the update ratio."""

from __future__ import annotations

import json

import numpy as np
import torch

from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import load_policy
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import RunConfig
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train

LOGGED = {"train/critic_loss", "train/actor_loss", "train/q_mean", "train/episode_return",
          "train/success", "train/flip", "perf/env_steps_per_s", "perf/updates_per_s",
          "eval/return", "eval/success_rate", "eval/flip_rate", "perf/wall_s"}
"""Keys every DDPG run on an env reporting success / flips logs."""


def test_dict_env_run_writes_everything(tmp_path, synth_config):
    cfg = synth_config()
    summary = train(cfg, tmp_path, progress=False)
    assert summary["steps"] == 120 and summary["updates"] == 120 - 40 + 1
    for name in ("config.json", "metrics.csv", "best.pt", "last.pt", "summary.json"):
        assert (tmp_path / name).is_file()
    assert any((tmp_path / "tb").iterdir())
    assert RunConfig.from_json(json.loads((tmp_path / "config.json").read_text())) == cfg
    snapshots = sorted(p.name for p in (tmp_path / "evals").iterdir())
    assert snapshots == ["step_000000060.pt", "step_000000120.pt"]  # eval_every=60 and the end
    assert load_checkpoint(tmp_path / "evals" / snapshots[0], require=("policy", "eval"))["step"] == 60
    metrics = read_metrics(tmp_path)
    assert LOGGED <= set(metrics)
    assert np.all(np.isfinite(metrics["train/critic_loss"][1]))
    policy = load_policy(tmp_path)
    obs = {k: v for k, v in policy.spec.as_dict(_obs(cfg)).items()}
    action = policy(obs)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1)


def _obs(cfg):
    import gymnasium as gym

    env = gym.make(cfg.env.env_id, **cfg.env.env_kwargs)
    return env.reset(seed=0)[0]


def test_acting_sees_the_replay_inputs(stacking_env_cls):
    env = stacking_env_cls()
    spec = ObsSpec.from_space(env.observation_space)
    buffer = ReplayBuffer(spec, 2, 10, memory_format=torch.channels_last)
    obs, _ = env.reset(seed=1)
    nxt, *_ = env.step(np.zeros(2, np.float32))
    buffer.add(obs, np.zeros(2, np.float32), 0.0, nxt, False, False)
    batch = buffer.sample(1)
    live = obs_to_tensors(spec, obs)
    for k in live:
        assert torch.equal(live[k], batch.obs[k])  # bit-identical network inputs


def test_updates_per_step_ratio(tmp_path, pendulum_config):
    summary = train(pendulum_config(total_steps=300, updates_per_step=0.5, eval_episodes=0),
                    tmp_path, progress=False)
    assert summary["updates"] == 100  # (300 - 100 + 1) steps at one update per two
    assert summary["last_eval"] is None and not (tmp_path / "best.pt").exists()


# --- DDPG's act / update contract, on Pendulum-v1 (no env steps needed) -------------------------------

def _ddpg(**overrides):
    """A small DDPG agent for Pendulum-v1's spaces; ``overrides`` are DDPGConfig fields."""
    import gymnasium as gym

    from flipper_rl.agents.algorithms.ddpg import DDPG, DDPGConfig
    from flipper_rl.agents.net_config import NetConfig

    env = gym.make("Pendulum-v1")
    torch.manual_seed(0)
    config = DDPGConfig(network=NetConfig(hidden=(16, 16), vector_dim=8), **overrides)
    return DDPG(config, ObsSpec.from_space(env.observation_space), env.action_space, np.random.SeedSequence(0))


PENDULUM_OBS = np.array([0.6, -0.8, 0.3], np.float32)


def _mu(agent) -> np.ndarray:
    return agent.deterministic(obs_to_tensors(agent.spec, PENDULUM_OBS))


def test_ddpg_warm_up_acts_uniformly_until_learning_starts_then_follows_the_policy():
    agent = _ddpg(learning_starts=5, noise="none")
    draws = []
    for steps in range(5):
        agent.steps = steps
        draws += [agent.act(PENDULUM_OBS) for _ in range(200)]
    draws = np.stack(draws)
    assert draws.dtype == np.float32 and draws.shape == (1000, 1)
    assert draws.min() >= -1.0 and draws.max() <= 1.0
    assert draws.min() < -0.99 and draws.max() > 0.99 and abs(draws.mean()) < 0.08  # uniform on [-1, 1]
    agent.steps = 5  # learning_starts reached: the policy acts (no noise here)
    np.testing.assert_array_equal(agent.act(PENDULUM_OBS), _mu(agent))
    assert not np.any(draws == _mu(agent))


def test_ddpg_without_random_warm_up_follows_the_policy_from_the_first_step():
    agent = _ddpg(learning_starts=5, random_warmup=False, noise="none")
    np.testing.assert_array_equal(agent.act(PENDULUM_OBS), _mu(agent))


def test_ddpg_exploring_action_is_the_policy_plus_noise_clipped():
    import copy

    agent = _ddpg(learning_starts=0, noise="gaussian", noise_sigma=0.3)
    twin = copy.deepcopy(agent.noise)  # draws the same noise as the agent's own
    mu = _mu(agent)
    for _ in range(50):
        expected = np.clip(mu + twin.sample(), -1.0, 1.0)
        action = agent.act(PENDULUM_OBS)
        assert action.dtype == np.float32
        np.testing.assert_allclose(action, expected, rtol=0, atol=1e-6)
    loud = _ddpg(learning_starts=0, noise="gaussian", noise_sigma=10.0)
    actions = np.stack([loud.act(PENDULUM_OBS) for _ in range(200)])
    assert actions.dtype == np.float32
    assert actions.min() == -1.0 and actions.max() == 1.0  # both bounds reached, none passed


def test_ddpg_updates_once_the_buffer_holds_a_batch_and_averages_the_step_metrics(monkeypatch):
    from flipper_rl.agents.protocol import Transition

    agent = _ddpg(learning_starts=0, batch_size=4, updates_per_step=3.0)
    for i in range(4):
        assert agent.update() == {}  # fewer than batch_size transitions stored
        agent.observe(Transition(PENDULUM_OBS, np.zeros(1, np.float32), float(i), PENDULUM_OBS, False, False, {}))
    losses = iter([1.0, 2.0, 6.0])
    monkeypatch.setattr(agent, "gradient_step", lambda batch: {"critic_loss": torch.tensor(next(losses))})
    assert agent.update() == {"critic_loss": 3.0, "updates": 3.0}  # the mean over the three steps
