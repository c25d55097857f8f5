"""TD3 through the run skeleton: bit-exact resume, Dict (conv) observations, the deployed policy, learning."""

from __future__ import annotations

import csv

import gymnasium as gym
import numpy as np
import pytest
import torch
from state_compare import assert_state_equal

from flipper_rl.agents.networks import Actor
from flipper_rl.agents.obs import PRIVILEGED_KEY
from flipper_rl.agents.policies.actor import PolicyController, load_policy
from flipper_rl.control.evaluation import evaluate
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py


def _pendulum(**overrides):
    values = dict(env_id="Pendulum-v1", total_steps=400, learning_starts=100, eval_every=200, eval_episodes=1,
                  checkpoint_every=200, log_every=100, hidden=(32, 32), vector_dim=16, buffer_size=1000,
                  torch_threads=1)
    return make_config(algo="td3", overrides={**values, **overrides})


def _synth(**overrides):
    values = dict(env_id=SYNTH_ID, env_kwargs={"episode_len": 30, "terminate_prob": 0.02}, total_steps=120,
                  learning_starts=40, batch_size=16, eval_every=60, eval_episodes=1, checkpoint_every=30,
                  log_every=20, conv_filters=(4, 8), hidden=(32,), vector_dim=8, buffer_size=300, torch_threads=1)
    return make_config(algo="td3", overrides={**values, **overrides})


def _rows(run) -> list[tuple[int, str, str]]:
    with open(run / "metrics.csv", newline="") as f:
        return [(int(r[0]), r[1], r[2]) for r in list(csv.reader(f))[1:] if not r[1].startswith("perf/")]


def test_resume_equals_uninterrupted_pendulum(tmp_path):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(_pendulum(total_steps=600), straight, progress=False)
    train(_pendulum(total_steps=400), split, progress=False)
    assert load_checkpoint(split / "last.pt", require=("agent",))["run"]["step"] == 400
    train(_pendulum(total_steps=600), split, resume=True, progress=False)
    a, b = (load_checkpoint(run / "last.pt", require=("agent",)) for run in (split, straight))
    assert_state_equal(a["agent"], b["agent"], "agent")  # networks, targets, optimisers, replay, RNGs, counters
    for key in ("step", "episode", "updates", "best_key", "next_eval", "next_checkpoint"):
        assert a["run"][key] == b["run"][key], key
    assert a["rng"] == b["rng"] and torch.equal(a["torch_rng"], b["torch_rng"])
    assert a["run"]["updates"] == 501 and a["agent"]["n_updates"] == 501
    assert _rows(split) == _rows(straight)


def test_dict_observation_run_and_deployed_policy(tmp_path):
    summary = train(_synth(), tmp_path, progress=False)
    assert summary["steps"] == 120 and summary["updates"] == 120 - 40 + 1
    metrics = read_metrics(tmp_path)
    assert {"train/critic_loss", "train/actor_loss", "train/q_mean", "eval/return"} <= set(metrics)
    assert np.all(np.isfinite(metrics["train/critic_loss"][1]))
    policy = load_policy(tmp_path)
    assert policy.algo == "td3" and isinstance(policy.actor, Actor)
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
def test_td3_learns_pendulum(tmp_path):
    # TD3 defaults with a smaller trunk (64, 64) for speed; seed 0 passes -250 by ~5000 steps
    cfg = make_config(algo="td3", overrides=dict(env_id="Pendulum-v1", total_steps=8000, eval_every=1000,
                                                 eval_episodes=5, seed=0, hidden=(64, 64), vector_dim=32,
                                                 torch_threads=1))
    train(cfg, tmp_path, progress=False)
    controller = PolicyController(load_policy(tmp_path))
    result, _ = evaluate(lambda s: controller, 10, 12345, progress=False, env_id="Pendulum-v1")
    assert result["mean_return"] > -250, result
