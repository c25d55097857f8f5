"""Checkpoint files: round trip, atomic writes, clear errors, policy loading."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flipper_rl.agents.policy import evaluate_gym
from flipper_rl.training.checkpoint import (
    CheckpointError,
    find_checkpoint,
    load_checkpoint,
    load_policy,
    save_checkpoint,
)
from flipper_rl.training.trainer import train


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    from flipper_rl.agents.config import make_config

    cfg = make_config("fast", overrides=dict(
        env_id="Pendulum-v1", total_steps=300, learning_starts=100, eval_every=200,
        eval_episodes=1, checkpoint_every=200, hidden=(32, 32), vector_dim=16,
        buffer_size=1000, torch_threads=1))
    run = tmp_path_factory.mktemp("run")
    train(cfg, run, progress=False)
    return run


def test_round_trip_keeps_tensors_and_python_state(tmp_path):
    rng = np.random.default_rng(3)
    payload = {"config": {"a": 1}, "obs_spec": {}, "action_low": [-1.0], "action_high": [1.0],
               "actor": {"w": torch.randn(3, 3)}, "rng": rng.bit_generator.state,
               "gen": torch.Generator().manual_seed(5).get_state()}
    save_checkpoint(tmp_path / "c.pt", payload)
    assert not (tmp_path / "c.pt.tmp").exists()
    back = load_checkpoint(tmp_path / "c.pt")
    assert torch.equal(back["actor"]["w"], payload["actor"]["w"])
    assert back["rng"] == payload["rng"] and torch.equal(back["gen"], payload["gen"])


def test_missing_corrupt_and_foreign_files(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nope.pt")
    good = tmp_path / "good.pt"
    save_checkpoint(good, {"actor": {"w": torch.randn(100, 100)}})
    data = good.read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError) as info:
        load_checkpoint(truncated, require=())
    assert str(truncated) in str(info.value) and "unreadable" in str(info.value)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(garbage, require=())
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(CheckpointError, match="not a flipper_rl checkpoint"):
        load_checkpoint(foreign, require=())
    with pytest.raises(CheckpointError, match=r"lacks entries \['config'"):
        load_checkpoint(good)


def test_find_and_load_policy(pendulum_run, tmp_path):
    assert find_checkpoint(pendulum_run).name == "best.pt"
    policy = load_policy(pendulum_run)
    action = policy(np.array([1.0, 0.0, 0.0], np.float32))
    assert action.shape == (1,) and -2.0 <= action[0] <= 2.0  # Pendulum's torque bounds
    last = load_policy(pendulum_run / "last.pt")
    assert np.allclose(last(np.zeros(3, np.float32)), last(np.zeros(3, np.float32)))
    result = evaluate_gym(policy, "Pendulum-v1", episodes=2, seed=0)
    assert set(result) >= {"mean_return", "returns"} and len(result["returns"]) == 2
    with pytest.raises(CheckpointError, match="neither"):
        load_policy(tmp_path)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_policy(tmp_path / "missing")


def test_corrupt_checkpoint_in_run_dir(pendulum_run, tmp_path):
    broken = tmp_path / "best.pt"
    broken.write_bytes((pendulum_run / "best.pt").read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="unreadable"):
        load_policy(tmp_path)
