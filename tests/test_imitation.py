"""Learning from demonstrations: dataset storage, the BC update, DAgger runs and resume."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import flipper_rl
from flipper_rl.agents.imitation import DemoDataset, bc_epoch
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.depth_codec import decode_depth, encode_depth
from flipper_rl.training.checkpoint import CheckpointError
from flipper_rl.training.dagger import ClimbConfig, _make_actor, train_climb


@pytest.fixture(scope="module")
def env():
    return gym.make(flipper_rl.ENV_ID, proprioception=True)


def test_dataset_round_trip_is_the_quantized_observation(env):
    spec = ObsSpec.from_space(env.observation_space)
    data = DemoDataset(spec, 2, capacity=3)
    obs, _ = env.reset(seed=0)
    observations = []
    for i in range(4):  # one more than capacity: the oldest is overwritten
        data.add(obs, np.array([i, -i], np.float32) / 4)
        observations.append(obs)
        obs, *_ = env.step(np.zeros(2, np.float32))
    assert data.size == 3
    batch, actions = data.batch(np.array([0]))  # slot 0 now holds sample 3
    expected = decode_depth(encode_depth(observations[3]["front_depth"]))
    assert np.array_equal(batch["front_depth"][0].numpy(), expected)
    assert np.array_equal(batch["imu"][0].numpy(), observations[3]["imu"])
    assert np.allclose(actions[0].numpy(), [0.75, -0.75])
    restored = DemoDataset(spec, 2, capacity=3)
    restored.load_state_dict(data.state_dict())
    assert np.array_equal(restored.batch(np.arange(3))[1].numpy(), data.batch(np.arange(3))[1].numpy())


def test_bc_epochs_fit_a_fixed_target(env):
    torch.manual_seed(0)
    spec = ObsSpec.from_space(env.observation_space)
    data = DemoDataset(spec, 2, capacity=64)
    obs, _ = env.reset(seed=0)
    for _ in range(32):
        data.add(obs, np.array([0.5, -0.25], np.float32))
        obs, *_ = env.step(np.zeros(2, np.float32))
    actor = _make_actor(ClimbConfig(), spec, 2)
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    rng = np.random.default_rng(0)
    first = bc_epoch(actor, opt, data, 16, rng)
    for _ in range(20):
        last = bc_epoch(actor, opt, data, 16, rng)
    assert last < first / 10


def test_bad_climb_config():
    with pytest.raises(ValueError, match="beta_decay"):
        ClimbConfig(beta_decay=1.5)


def test_dagger_run_resume_continues_and_missing_checkpoint_errors(tmp_path):
    cfg = ClimbConfig(iterations=1, episodes_per_iteration=1, epochs_per_iteration=1, eval_episodes=1,
                      batch_size=64)
    first = train_climb(cfg, tmp_path / "run")
    assert first["iterations"] == 1 and (tmp_path / "run" / "last.pt").is_file()
    second = train_climb(ClimbConfig(iterations=2), tmp_path / "run", resume=True)
    assert second["iterations"] == 2 and second["env_steps"] > first["env_steps"]
    with pytest.raises(CheckpointError, match="does not exist"):
        train_climb(cfg, tmp_path / "nothing", resume=True)


def test_train_preset_climb_from_the_cli(tmp_path):
    from typer.testing import CliRunner

    from flipper_rl.cli import app

    runner = CliRunner()
    args = ["train", "--preset", "climb", "--out", str(tmp_path / "c"), "--set", "iterations=1",
            "--set", "episodes_per_iteration=1", "--set", "eval_episodes=1", "--set", "epochs_per_iteration=1"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "c" / "best.pt").is_file() and (tmp_path / "c" / "rounds" / "round_001.pt").is_file()
    again = runner.invoke(app, args)
    assert again.exit_code != 0 and "--resume" in again.output
    bad = runner.invoke(app, ["train", "--preset", "climb", "--out", str(tmp_path / "d"), "--set", "lr=-1"])
    assert bad.exit_code != 0 and "lr" in bad.output
    evaluated = runner.invoke(app, ["eval", "--policy", str(tmp_path / "c"), "--episodes", "1", "--json"])
    assert evaluated.exit_code == 0, evaluated.output
