"""The run skeleton: outputs, logged keys (the same for every algorithm), Dict observations,
acting == training inputs, the update ratio."""

from __future__ import annotations

import json

import numpy as np
import torch

from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policy import load_policy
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
