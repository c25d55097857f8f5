"""Resuming a run reproduces the uninterrupted run bit for bit, logs included; bad resumes are clear errors."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from flipper_rl.agents.algorithms.ddpg import DDPG
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.storage import CheckpointError, load_checkpoint
from flipper_rl.training.config import RunConfig
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train


def _last(run):
    return load_checkpoint(run / "last.pt", require=("agent",))


def _assert_same(a, b):
    for net in ("actor", "critic", "actor_target", "critic_target"):
        for k, v in a["agent"][net].items():
            assert torch.equal(v, b["agent"][net][k]), f"{net}.{k} differs"
    for key in ("step", "episode", "updates", "best_key", "next_eval", "next_checkpoint"):
        assert a["run"][key] == b["run"][key], key
    assert torch.equal(a["agent"]["replay"]["generator"], b["agent"]["replay"]["generator"])
    assert a["rng"] == b["rng"] and a["agent"]["noise"]["rng"] == b["agent"]["noise"]["rng"]


def _rows(run) -> list[tuple[int, str, str]]:
    """(step, key, value) of every logged row except timings, in file order."""
    with open(run / "metrics.csv", newline="") as f:
        return [(int(r[0]), r[1], r[2]) for r in list(csv.reader(f))[1:]
                if not r[1].startswith("perf/")]


def test_resume_equals_uninterrupted_pendulum(tmp_path, pendulum_config):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(pendulum_config(total_steps=600), straight, progress=False)
    train(pendulum_config(total_steps=400), split, progress=False)
    first = _last(split)
    train(pendulum_config(total_steps=600), split, resume=True, progress=False)
    _assert_same(_last(split), _last(straight))
    assert first["run"]["step"] == 400
    assert _rows(split) == _rows(straight)  # no duplicated, no missing rows around the resume
    assert b"\r" not in (split / "metrics.csv").read_bytes()  # one line ending throughout


def test_one_more_update_after_reload_is_bit_identical(tmp_path, pendulum_config):
    cfg = pendulum_config(total_steps=400)
    train(cfg, tmp_path, progress=False)
    ckpt = _last(tmp_path)
    import gymnasium as gym

    space = gym.make("Pendulum-v1").action_space
    spec = ObsSpec.from_json(ckpt["policy"]["obs_spec"])
    params = []
    for _ in range(2):
        agent = DDPG(cfg.agent, spec, space, np.random.SeedSequence(99))
        agent.load_state_dict(ckpt["agent"])
        agent.gradient_step(agent.buffer.sample(cfg.agent.batch_size))
        params.append([p.detach().clone() for p in agent.actor.parameters()]
                      + [p.detach().clone() for p in agent.critic_target.parameters()])
    assert all(torch.equal(a, b) for a, b in zip(*params, strict=True))


def test_killed_mid_run_resumes_from_last_checkpoint(tmp_path, synth_config, monkeypatch):
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    train(synth_config(), straight, progress=False)
    calls = {"n": 0}
    original = DDPG.gradient_step

    def dying_step(self, batch):
        calls["n"] += 1
        if calls["n"] == 55:  # mid-episode, after the step-90 checkpoint
            raise KeyboardInterrupt
        return original(self, batch)

    monkeypatch.setattr(DDPG, "gradient_step", dying_step)
    with pytest.raises(KeyboardInterrupt):
        train(synth_config(), killed, progress=False)
    monkeypatch.setattr(DDPG, "gradient_step", original)
    saved_step = _last(killed)["run"]["step"]
    assert 0 < saved_step < 120
    train(synth_config(), killed, resume=True, progress=False)
    _assert_same(_last(killed), _last(straight))
    assert _rows(killed) == _rows(straight)


def test_resuming_a_finished_run_does_nothing(tmp_path, pendulum_config):
    train(pendulum_config(total_steps=200), tmp_path, progress=False)
    before = (tmp_path / "metrics.csv").read_bytes()
    again = train(pendulum_config(total_steps=200), tmp_path, resume=True, progress=False)
    assert "already complete" in again["note"] and again["steps"] == 200
    assert (tmp_path / "metrics.csv").read_bytes() == before  # no second final evaluation
    longer = train(pendulum_config(total_steps=300), tmp_path, resume=True, progress=False)
    assert longer["steps"] == 300
    assert [s for s, k, _ in _rows(tmp_path) if k == "eval/return"] == [200, 300]


def test_time_checkpoints_come_before_step_checkpoints(tmp_path, synth_config):
    cfg = synth_config(checkpoint_every=None, checkpoint_every_s=1e-6, total_steps=70)
    run = tmp_path / "run"
    train(cfg, run, progress=False)
    ckpt = _last(run)
    assert ckpt["run"]["step"] == 70 and ckpt["run"]["next_checkpoint"] is None


def test_config_without_checkpoint_starts_again_from_its_config(tmp_path, pendulum_config):
    cfg = pendulum_config(total_steps=200)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(__import__("json").dumps(cfg.to_json()))
    (run / "metrics.csv").write_text("step,key,value,wall_time\n5,train/x,1.0,0\n9,tr")  # torn last row
    result = train(cfg, run, resume=True, progress=False)
    assert "no checkpoint yet" in result["note"] and result["steps"] == 200
    assert "train/x" not in read_metrics(run)
    with pytest.raises(FileExistsError, match="--resume"):  # a new run into it is refused
        train(cfg, tmp_path / "run", progress=False)


def test_new_run_into_a_killed_run_without_checkpoint_is_refused(tmp_path, pendulum_config):
    cfg = pendulum_config()
    (tmp_path / "config.json").write_text(__import__("json").dumps(cfg.to_json()))
    with pytest.raises(FileExistsError, match="config.json"):
        train(cfg, tmp_path, progress=False)


def test_torn_metrics_row_is_dropped_on_resume_and_ignored_by_readers(tmp_path, pendulum_config):
    train(pendulum_config(total_steps=200), tmp_path, progress=False)
    with open(tmp_path / "metrics.csv", "a") as f:
        f.write("999,train/episode_ret")  # a kill mid-write
    assert 999 not in read_metrics(tmp_path)["train/episode_return"][0]
    train(pendulum_config(total_steps=300), tmp_path, resume=True, progress=False)
    assert all(s <= 300 for s, _, _ in _rows(tmp_path))
    assert "train/episode_ret\n" not in (tmp_path / "metrics.csv").read_text()


def test_resume_errors(tmp_path, pendulum_config):
    with pytest.raises(CheckpointError, match="neither"):
        train(pendulum_config(), tmp_path / "empty", resume=True, progress=False)
    train(pendulum_config(total_steps=200), tmp_path / "run", progress=False)
    with pytest.raises(FileExistsError):
        train(pendulum_config(total_steps=200), tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="agent.tau"):
        train(pendulum_config(tau=0.5), tmp_path / "run", resume=True, progress=False)
    (tmp_path / "run" / "last.pt").write_bytes(b"\0" * 100)
    with pytest.raises(CheckpointError, match="unreadable"):
        train(pendulum_config(), tmp_path / "run", resume=True, progress=False)
    assert isinstance(RunConfig.from_json(pendulum_config().to_json()), RunConfig)
