"""Training runs: outputs, logged keys, Dict observations, acting == training inputs."""

from __future__ import annotations

import json

import numpy as np
import torch

from flipper_rl.agents.config import AgentConfig
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.training.checkpoint import load_policy
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.trainer import train

LOGGED = {"losses/critic", "losses/actor", "losses/q_mean", "charts/episode_return",
          "charts/success", "charts/flips", "perf/env_steps_per_s", "perf/updates_per_s",
          "eval/return", "eval/success"}


def test_dict_env_run_writes_everything(tmp_path, synth_config):
    cfg = synth_config()
    summary = train(cfg, tmp_path, progress=False)
    assert summary["steps"] == 120 and summary["updates"] == 120 - 40 + 1
    for name in ("config.json", "metrics.csv", "best.pt", "last.pt"):
        assert (tmp_path / name).is_file()
    assert any((tmp_path / "tb").iterdir())
    assert AgentConfig.from_json(json.loads((tmp_path / "config.json").read_text())) == cfg
    metrics = read_metrics(tmp_path)
    assert LOGGED <= set(metrics)
    assert np.all(np.isfinite(metrics["losses/critic"][1]))
    policy = load_policy(tmp_path)
    obs = {k: v for k, v in policy.spec.as_dict(_obs(cfg)).items()}
    action = policy(obs)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1)


def _obs(cfg):
    import gymnasium as gym

    env = gym.make(cfg.env_id, **cfg.env_kwargs)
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
    assert summary["last_eval"] is None
