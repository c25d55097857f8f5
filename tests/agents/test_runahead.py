"""The run-ahead collector: envs that step on alone, in a fixed merged order, within a bound."""

from __future__ import annotations

import os
import threading
import time

import gymnasium as gym
import numpy as np
import pytest

from flipper_rl.envs.runahead import RunAheadVectorEnv
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py
JITTER_ID = "FlipperSyntheticJitter-v0"


class _Jitter(gym.Wrapper):
    """Sleeps 0-2 ms per step, drawn from the OS (never from a seed), so that which env's thread
    ends its step first changes from run to run."""

    def step(self, action):
        time.sleep(os.urandom(1)[0] / 255 * 2e-3)
        return self.env.step(action)


def _jittery(**kwargs) -> gym.Env:
    return _Jitter(gym.make(SYNTH_ID, **kwargs))


if JITTER_ID not in gym.registry:
    gym.register(JITTER_ID, entry_point=_jittery)


class _Counting(gym.Wrapper):
    """Counts its steps (read from the test's thread while the env's thread steps)."""

    def __init__(self, env) -> None:
        super().__init__(env)
        self.count = 0

    def step(self, action):
        self.count += 1
        return self.env.step(action)


class _Failing(gym.Wrapper):
    def step(self, action):
        raise OSError("the robot fell off the table")


def _state_equal(a, b) -> bool:
    """Checkpoint contents equal, bit for bit (arrays and tensors by value, the rest by ==)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_state_equal(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_state_equal(x, y) for x, y in zip(a, b, strict=True))
    if hasattr(a, "shape"):
        return np.array_equal(np.asarray(a), np.asarray(b))
    return a == b


def test_the_same_seed_gives_the_same_run_bit_for_bit_whatever_the_threads_timing(tmp_path, synth_config):
    runs = []
    for name in ("a", "b"):
        cfg = synth_config(env_id=JITTER_ID, num_envs=2, total_steps=100, vector_env="runahead",
                           env_kwargs={"episode_len": 20, "terminate_prob": 0.05})
        train(cfg, tmp_path / name, progress=False)
        runs.append(load_checkpoint(tmp_path / name / "last.pt", require=("agent",))["agent"])
    assert runs[0]["replay"]["count"] == 100 and runs[0]["n_updates"] > 0
    assert _state_equal(runs[0], runs[1])  # weights, optimisers, every stored transition, the draws
    logs = [{k: (list(s), list(v)) for k, (s, v) in read_metrics(tmp_path / n).items() if not k.startswith("perf/")}
            for n in ("a", "b")]
    assert logs[0] == logs[1] and "train/episode_return" in logs[0]
    other = synth_config(env_id=JITTER_ID, num_envs=2, total_steps=100, vector_env="runahead", seed=1,
                         env_kwargs={"episode_len": 20, "terminate_prob": 0.05})
    train(other, tmp_path / "seed1", progress=False)
    assert not _state_equal(runs[0], load_checkpoint(tmp_path / "seed1" / "last.pt", require=("agent",))["agent"])


def test_a_runahead_training_run_logs_every_episode_and_resumes(tmp_path, synth_config):
    cfg = synth_config(num_envs=2, total_steps=120, vector_env="runahead", env_kwargs={"episode_len": 30})
    summary = train(cfg, tmp_path, progress=False)
    assert summary["steps"] == 120 and summary["episodes"] == 4 and summary["updates"] > 0
    assert list(read_metrics(tmp_path)["train/episode_return"][0]) == [59, 60, 119, 120]  # env 0, env 1, ...
    agent = load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]
    assert agent["replay"]["count"] == 120
    longer = train(synth_config(num_envs=2, total_steps=180, vector_env="runahead",
                                env_kwargs={"episode_len": 30}), tmp_path, resume=True, progress=False)
    assert longer["steps"] == 180 and np.isfinite(longer["last_eval"]["mean_return"])


def _wait_for(condition, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def test_an_env_steps_on_alone_but_never_more_than_lag_steps_ahead():
    vec = RunAheadVectorEnv([lambda: _Counting(gym.make(SYNTH_ID, episode_len=50))] * 2, lag=3)
    try:
        vec.reset(seed=[0, 1])
        counters = [env for env in vec.envs]
        for _ in range(10):
            vec.send(0, np.zeros(2, np.float32))
        _wait_for(lambda: counters[0].count == 3)  # env 1 has no action: env 0 does not wait for it
        time.sleep(0.1)
        assert counters[0].count == 3 and vec.steps_started(0) == 3 and counters[1].count == 0
        held_back = r"call\('episode_len'\) with more than lag=3 steps in flight in envs \[0\]"
        with pytest.raises(RuntimeError, match=held_back):
            vec.get_attr("episode_len")  # it would queue behind the steps the bound holds back
        vec.recv(0)
        _wait_for(lambda: counters[0].count == 4)
        time.sleep(0.05)
        assert counters[0].count == 4 and vec.in_flight(0) == 9
        for _ in range(9):
            vec.recv(0)
        assert counters[0].count == 10 and vec.in_flight(0) == 0
    finally:
        vec.close()


def test_each_env_keeps_the_order_of_its_own_actions():
    vec = RunAheadVectorEnv([lambda: gym.make("Pendulum-v1")] * 2, lag=5)
    single = gym.make("Pendulum-v1")
    try:
        vec.reset(seed=[7, 8])
        single.reset(seed=8)
        actions = np.linspace(-2, 2, 12, dtype=np.float32)[:, None]
        for a in actions:
            vec.send(1, a)  # env 1 only, all queued at once
        for a in actions:
            obs, reward, *_ = vec.recv(1)
            expected, expected_reward, *_ = single.step(a)
            assert np.array_equal(obs, expected) and reward == expected_reward
    finally:
        vec.close()
        single.close()


def test_the_collector_keeps_one_step_in_flight_per_env(synth_config):
    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.policies.actor import env_action_fn
    from flipper_rl.agents.registry import algorithm
    from flipper_rl.training.runahead import RunAheadEnvs

    cfg = synth_config(num_envs=2, vector_env="runahead")
    env = gym.make(SYNTH_ID)
    agent = algorithm(cfg.algo)[1](cfg.agent, ObsSpec.from_space(env.observation_space), env.action_space,
                                   np.random.SeedSequence(0), SYNTH_ID)
    collector = RunAheadEnvs(lambda: gym.make(SYNTH_ID, episode_len=5), 2, np.random.default_rng(0),
                             env_action_fn(env.action_space), agent)
    learned = []
    try:
        for _ in range(7):
            out = collector.step(agent, learned.append)
            assert [i for i, _ in out] == [0, 1]  # the fixed merged order
            assert [collector.envs.in_flight(i) for i in range(2)] == [1, 1]
        assert learned == [1] * 14 and agent.steps == 14
        assert collector.envs.get_attr("episode_len") == (5, 5)  # read in each env's thread
    finally:
        collector.close()
        env.close()


def test_errors_name_what_is_allowed(tmp_path):
    with pytest.raises(ValueError, match=r"loop.vector_env.*'fibres'.*one of 'subprocess', 'threads', 'runahead'"):
        make_config("fast", sets=["vector_env=fibres"])
    with pytest.raises(ValueError, match=r"lag=0.*allowed"):
        RunAheadVectorEnv([lambda: gym.make(SYNTH_ID)], lag=0)
    climb = make_config("climb", sets=["num_envs=2", "vector_env=runahead", "iterations=1"])
    with pytest.raises(ValueError, match=r"num_envs=2: \w+ reads the env.s true state.*num_envs=1"):
        train(climb, tmp_path, progress=False)
    vec = RunAheadVectorEnv([lambda: gym.make(SYNTH_ID), lambda: _Failing(gym.make(SYNTH_ID))])
    try:
        vec.reset(seed=[0, 1])
        with pytest.raises(RuntimeError, match=r"recv\(0\): env 0 has no step in flight"):
            vec.recv(0)
        vec.send(0, np.zeros(2, np.float32))
        with pytest.raises(RuntimeError, match=r"reset\(\) with steps in flight in envs \[0\]"):
            vec.reset(seed=[0, 1])
        vec.recv(0)
        vec.send(1, np.zeros(2, np.float32))
        with pytest.raises(RuntimeError, match="env 1 raised in its step 0: OSError") as caught:
            vec.recv(1)
        assert isinstance(caught.value.__cause__, OSError)
    finally:
        vec.close()
    assert not any(t.name.startswith("runahead-env") for t in threading.enumerate())  # close() joined them
