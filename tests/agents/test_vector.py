"""Vectorised collection: several envs in subprocesses feed one agent through the same skeleton."""

from __future__ import annotations

import numpy as np
import pytest

from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train


def test_two_envs_fill_the_replay_with_both_streams_and_resume(tmp_path, synth_config):
    cfg = synth_config(num_envs=2, total_steps=120, env_kwargs={"episode_len": 30})
    summary = train(cfg, tmp_path, progress=False)
    assert summary["steps"] == 120 and summary["episodes"] == 4  # 2 envs x 2 episodes of 30 steps
    assert summary["updates"] > 0
    returns = read_metrics(tmp_path)["train/episode_return"]
    assert list(returns[0]) == [59, 60, 119, 120]  # both envs end an episode every 30 of their steps
    replay = load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]["replay"]
    assert replay["count"] == 120
    longer = train(synth_config(num_envs=2, total_steps=180, env_kwargs={"episode_len": 30}), tmp_path,
                   resume=True, progress=False)
    assert longer["steps"] == 180 and np.isfinite(longer["last_eval"]["mean_return"])


def test_agents_that_read_the_env_need_one_env(tmp_path):
    cfg = make_config("climb", sets=["num_envs=2", "iterations=1", "episodes_per_iteration=1"])
    with pytest.raises(ValueError, match=r"num_envs=2: \w+ reads the env.s true state.*num_envs=1"):
        train(cfg, tmp_path, progress=False)
