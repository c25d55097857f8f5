"""Vectorised collection: several envs in subprocesses or threads feed one agent through the same skeleton
(the run-ahead collector's own tests: tests/agents/test_runahead.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flipper_rl
from flipper_rl.envs.runahead import RunAheadVectorEnv
from flipper_rl.envs.threaded import ThreadedVectorEnv
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.collect import STEP_INFO_KEYS, VECTOR_ENVS, vector_envs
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


@pytest.mark.parametrize("kind", VECTOR_ENVS)
def test_workers_send_back_only_the_info_the_skeleton_reads(kind):
    def make():
        return _ExtraInfo(gym.make(SYNTH_ID, episode_len=4, terminate_prob=0.0))

    envs = vector_envs(make, 2, kind)
    try:
        infos = _infos_until_an_episode_ends(envs)
    finally:
        envs.close()
    keys = {k for info in infos for k in info if not k.startswith("_") and k not in ("final_info", "final_obs")}
    assert keys == {"success", "flipped"} and keys <= set(STEP_INFO_KEYS)
    everything = vector_envs(make, 2, kind, info_keys=None)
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


def test_a_threaded_run_is_the_subprocess_run_bit_for_bit(tmp_path, synth_config):
    """Same seeds, same envs, same order of calls: where the envs step changes nothing the agent sees."""
    runs, lockstep = {}, ("subprocess", "threads")
    for kind in lockstep:
        cfg = synth_config(num_envs=2, total_steps=90, vector_env=kind,
                           env_kwargs={"episode_len": 20, "terminate_prob": 0.05})
        train(cfg, tmp_path / kind, progress=False)
        runs[kind] = load_checkpoint(tmp_path / kind / "last.pt", require=("agent",))
    a, b = (runs[k]["agent"] for k in lockstep)
    for net in ("actor", "critic"):
        assert all(np.array_equal(a[net][k], b[net][k]) for k in a[net]), net
    assert a["replay"]["count"] == b["replay"]["count"] == 90
    logs = [{key: (list(steps), list(values)) for key, (steps, values) in read_metrics(tmp_path / k).items()
             if not key.startswith("perf/")} for k in lockstep]
    assert logs[0] == logs[1] and "train/episode_return" in logs[0]


@pytest.mark.parametrize("vector_cls", [ThreadedVectorEnv, RunAheadVectorEnv])
def test_each_threaded_stairs_env_steps_as_the_single_env_does(vector_cls):
    """Real physics in two threads at once: each env's observations equal its own single env's, bit for bit,
    across a same-step autoreset."""
    def make():
        return gym.make(flipper_rl.ENV_ID, max_episode_steps=6)

    actions = np.random.default_rng(0).uniform(-1, 1, (14, 2, 2)).astype(np.float32)
    vec = vector_cls([make, make])
    singles = [make(), make()]
    try:
        obs, _ = vec.reset(seed=[3, 4])
        for i, (env, seed) in enumerate(zip(singles, (3, 4), strict=True)):
            first = env.reset(seed=seed)[0]
            assert all(np.array_equal(obs[key][i], first[key]) for key in first)
        for step_actions in actions:
            obs, rewards, terms, truncs, info = vec.step(step_actions)
            for i, env in enumerate(singles):
                o, r, te, tr, _ = env.step(step_actions[i])
                assert r == rewards[i] and te == terms[i] and tr == truncs[i]
                if te or tr:
                    for key in o:
                        assert np.array_equal(info["final_obs"][i][key], o[key]), key
                    o, _ = env.reset()
                for key in o:
                    assert np.array_equal(obs[key][i], o[key]), (key, i)
        assert vec.call("unwrapped")[0] is not singles[0].unwrapped
    finally:
        vec.close()
        for env in singles:
            env.close()


def test_a_threaded_step_wait_needs_its_step_async():
    vec = ThreadedVectorEnv([lambda: gym.make(SYNTH_ID, episode_len=3)] * 2)
    try:
        vec.reset(seed=[0, 1])
        with pytest.raises(RuntimeError, match="without step_async"):
            vec.step_wait()
        vec.step_async(np.zeros((2, 2), np.float32))
        with pytest.raises(RuntimeError, match="twice"):
            vec.step_async(np.zeros((2, 2), np.float32))
        vec.step_wait()
    finally:
        vec.close()
    with pytest.raises(ValueError, match="vector_env='fibres'.*subprocess"):
        vector_envs(lambda: gym.make(SYNTH_ID), 2, "fibres")
