"""Resuming a run reproduces the uninterrupted run bit for bit."""

from __future__ import annotations

import pytest
import torch

from flipper_rl.agents.ddpg import DDPG
from flipper_rl.training.checkpoint import CheckpointError, load_checkpoint
from flipper_rl.training.trainer import train


def _agent_state(run):
    return load_checkpoint(run / "last.pt", require=("agent",))


def _assert_same(a, b):
    for net in ("actor", "critic", "actor_target", "critic_target"):
        for k, v in a["agent"][net].items():
            assert torch.equal(v, b["agent"][net][k]), f"{net}.{k} differs"
    assert a["trainer"] == b["trainer"]
    assert torch.equal(a["replay"]["generator"], b["replay"]["generator"])
    assert a["rng"] == b["rng"] and a["noise"]["rng"] == b["noise"]["rng"]


def test_resume_equals_uninterrupted_pendulum(tmp_path, pendulum_config):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(pendulum_config(total_steps=600), straight, progress=False)
    train(pendulum_config(total_steps=400), split, progress=False)
    first = _agent_state(split)
    train(pendulum_config(total_steps=600), split, resume=True, progress=False)
    _assert_same(_agent_state(split), _agent_state(straight))
    assert first["trainer"]["step"] == 400


def test_one_more_update_after_reload_is_bit_identical(tmp_path, pendulum_config):
    cfg = pendulum_config(total_steps=400)
    train(cfg, tmp_path, progress=False)
    ckpt = _agent_state(tmp_path)
    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.replay import ReplayBuffer

    spec = ObsSpec.from_json(ckpt["obs_spec"])
    params = []
    for _ in range(2):
        agent = DDPG(spec, 1, cfg)
        agent.load_state_dict(ckpt["agent"])
        buffer = ReplayBuffer(spec, 1, cfg.buffer_size)
        buffer.load_state_dict(ckpt["replay"])
        agent.update(buffer.sample(cfg.batch_size))
        params.append([p.detach().clone() for p in agent.actor.parameters()]
                      + [p.detach().clone() for p in agent.critic_target.parameters()])
    assert all(torch.equal(a, b) for a, b in zip(*params, strict=True))


def test_killed_mid_run_resumes_from_last_checkpoint(tmp_path, synth_config, monkeypatch):
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    train(synth_config(), straight, progress=False)
    calls = {"n": 0}
    original = DDPG.update

    def dying_update(self, batch):
        calls["n"] += 1
        if calls["n"] == 55:  # mid-episode, after the step-90 checkpoint
            raise KeyboardInterrupt
        return original(self, batch)

    monkeypatch.setattr(DDPG, "update", dying_update)
    with pytest.raises(KeyboardInterrupt):
        train(synth_config(), killed, progress=False)
    monkeypatch.setattr(DDPG, "update", original)
    saved_step = _agent_state(killed)["trainer"]["step"]
    assert 0 < saved_step < 120
    train(synth_config(), killed, resume=True, progress=False)
    _assert_same(_agent_state(killed), _agent_state(straight))
    steps = [int(line.split(",")[0]) for line in
             (killed / "metrics.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps)  # rows after the checkpoint were not duplicated


def test_resume_errors(tmp_path, pendulum_config):
    with pytest.raises(CheckpointError, match="does not exist"):
        train(pendulum_config(), tmp_path / "empty", resume=True, progress=False)
    train(pendulum_config(total_steps=200), tmp_path / "run", progress=False)
    with pytest.raises(FileExistsError):
        train(pendulum_config(total_steps=200), tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="'tau'|tau"):
        train(pendulum_config(tau=0.5), tmp_path / "run", resume=True, progress=False)
    (tmp_path / "run" / "last.pt").write_bytes(b"\0" * 100)
    with pytest.raises(CheckpointError, match="unreadable"):
        train(pendulum_config(), tmp_path / "run", resume=True, progress=False)
