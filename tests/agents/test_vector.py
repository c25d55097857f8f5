"""Vectorised collection: several envs in subprocesses feed one agent through the same skeleton."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from flipper_rl.storage import load_checkpoint
from flipper_rl.training.collect import STEP_INFO_KEYS, async_envs
from flipper_rl.training.config import make_config
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py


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


class _ExtraInfo(gym.Wrapper):
    """Adds an info entry that no part of the run skeleton reads."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "extra": 1.0}


def _infos_until_an_episode_ends(envs) -> list[dict]:
    """The step infos of the steps of a first episode, the last one from ``final_info``
    (same-step autoreset: the ending step's own info holds the next episode's reset info)."""
    envs.reset(seed=[0, 1])
    infos = []
    for _ in range(10):
        *_, terms, truncs, info = envs.step(np.zeros((2, 2), np.float32))
        if np.any(terms | truncs):
            return [*infos, info["final_info"]]
        infos.append(info)
    raise AssertionError("no episode ended in 10 steps")


def test_workers_send_back_only_the_info_the_skeleton_reads():
    def make():
        return _ExtraInfo(gym.make(SYNTH_ID, episode_len=4, terminate_prob=0.0))

    envs = async_envs(make, 2)
    try:
        infos = _infos_until_an_episode_ends(envs)
    finally:
        envs.close()
    keys = {k for info in infos for k in info if not k.startswith("_") and k not in ("final_info", "final_obs")}
    assert keys == {"success", "flipped"} and keys <= set(STEP_INFO_KEYS)
    everything = async_envs(make, 2, info_keys=None)
    try:
        infos = _infos_until_an_episode_ends(everything)
    finally:
        everything.close()
    assert all("extra" in info for info in infos)


def test_a_vector_run_still_logs_every_episode_outcome(tmp_path, synth_config):
    cfg = synth_config(num_envs=2, total_steps=120, env_kwargs={"episode_len": 30, "terminate_prob": 0.05})
    summary = train(cfg, tmp_path, progress=False)
    metrics = read_metrics(tmp_path)
    for key in ("train/success", "train/flip"):  # the synthetic env's flag names
        assert len(metrics[key][0]) == summary["episodes"]
    assert sum(metrics["train/flip"][1]) >= 1  # terminations (its "flips") reached the log as such
