"""Checkpoint files: round trip, atomic writes, clear errors, policy loading."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import build_actor
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, PolicyController, load_policy, scale_action
from flipper_rl.control.evaluation import evaluate
from flipper_rl.storage import CheckpointError, find_checkpoint, load_checkpoint, save_checkpoint
from flipper_rl.training.run import train

PENDULUM_OBS_LOW = np.array([-1.0, -1.0, -8.0], np.float32)
PENDULUM_OBS_HIGH = -PENDULUM_OBS_LOW


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    from flipper_rl.training.config import make_config

    cfg = make_config("fast", overrides=dict(
        env_id="Pendulum-v1", total_steps=300, learning_starts=100, eval_every=200,
        eval_episodes=1, checkpoint_every=200, hidden=(32, 32), vector_dim=16,
        buffer_size=1000, torch_threads=1))
    run = tmp_path_factory.mktemp("run")
    train(cfg, run, progress=False)
    return run


def _observations(n: int = 16) -> list[np.ndarray]:
    """``n`` Pendulum observations (cos, sin, angular velocity) spread over the observation box."""
    rng = np.random.default_rng(0)
    return [rng.uniform(PENDULUM_OBS_LOW, PENDULUM_OBS_HIGH).astype(np.float32) for _ in range(n)]


def _actions(actor, spec: ObsSpec, low, high, observations) -> np.ndarray:
    """Env-scale actions of ``actor`` (eval mode, no grad) on each observation, stacked."""
    actor.eval()
    with torch.no_grad():
        return np.stack([scale_action(actor(obs_to_tensors(spec, o)).numpy()[0], np.asarray(low, np.float32),
                                      np.asarray(high, np.float32)) for o in observations])


def _actor(spec: ObsSpec, action_dim: int, network: NetConfig, state_dict=None, seed: int = 123):
    """An actor of the given architecture: freshly initialised from ``seed``, or with ``state_dict``."""
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        actor = build_actor(spec, action_dim, network)
    if state_dict is not None:
        actor.load_state_dict(state_dict)
    return actor


def test_round_trip_keeps_tensors_and_python_state(tmp_path):
    rng = np.random.default_rng(3)
    payload = {"config": {"a": 1}, "policy": {"state_dict": {"w": torch.randn(3, 3)}},
               "rng": rng.bit_generator.state, "gen": torch.Generator().manual_seed(5).get_state()}
    save_checkpoint(tmp_path / "c.pt", payload)
    assert not (tmp_path / "c.pt.tmp").exists()
    back = load_checkpoint(tmp_path / "c.pt")
    assert torch.equal(back["policy"]["state_dict"]["w"], payload["policy"]["state_dict"]["w"])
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
    future = tmp_path / "future.pt"
    torch.save({"format": "flipper_rl.checkpoint", "version": 99, "policy": {}}, future)
    with pytest.raises(CheckpointError, match="format version 99"):
        load_checkpoint(future)
    with pytest.raises(CheckpointError, match=r"lacks entries \['policy'\]"):
        load_checkpoint(good)


def test_saved_policy_acts_as_the_original_network(tmp_path):
    """save -> load_policy gives the very network that was saved, not a freshly built one."""
    spec = ObsSpec.from_space(_pendulum_space())
    network = NetConfig(hidden=(16, 16), vector_dim=8)
    original = _actor(spec, 1, network, seed=1)
    with torch.no_grad():  # the output layer starts at +-3e-3: make the actions far from 0
        for p in original.parameters():
            p.mul_(8.0)
    policy = Policy(original, spec, np.array([-2.0], np.float32), np.array([2.0], np.float32), network,
                    algo="ddpg", env_id="Pendulum-v1")
    save_checkpoint(tmp_path / "p.pt", {"policy": policy.to_payload()})
    loaded = load_policy(tmp_path / "p.pt")
    obs = _observations()
    want = _actions(original, spec, [-2.0], [2.0], obs)
    got = np.stack([loaded(o) for o in obs])
    np.testing.assert_array_equal(got, want)
    assert np.ptp(want) > 0.1, "the observations give distinct actions"
    fresh = _actions(_actor(spec, 1, network, seed=2), spec, [-2.0], [2.0], obs)
    assert np.abs(got - fresh).max() > 0.1, "the saved weights decide the actions"


def _pendulum_space():
    import gymnasium as gym

    return gym.make("Pendulum-v1").observation_space


def test_find_and_load_policy(pendulum_run, tmp_path):
    assert find_checkpoint(pendulum_run).name == "best.pt"
    policy = load_policy(pendulum_run)
    obs = _observations()
    action = policy(obs[0])
    assert action.shape == (1,) and -2.0 <= action[0] <= 2.0  # Pendulum's torque bounds
    # last.pt's deployable policy is the training agent's actor (saved for resuming alongside it),
    # not its slowly following target network nor an untrained one.
    last = load_policy(pendulum_run / "last.pt")
    payload = load_checkpoint(pendulum_run / "last.pt", require=("policy", "agent"))
    entry = payload["policy"]
    spec, network = ObsSpec.from_json(entry["obs_spec"]), NetConfig.from_json(entry["network"])
    got = np.stack([last(o) for o in obs])

    def actions_of(state_dict):
        return _actions(_actor(spec, 1, network, state_dict), spec, entry["action_low"], entry["action_high"], obs)

    np.testing.assert_allclose(got, actions_of(payload["agent"]["actor"]), rtol=0, atol=1e-6)
    assert np.abs(got - actions_of(payload["agent"]["actor_target"])).max() > 0.01
    assert np.abs(got - actions_of(None)).max() > 0.01
    summary, results = evaluate(lambda seed: PolicyController(policy), 2, seed=0, env_id="Pendulum-v1",
                                progress=False)
    assert summary["episodes"] == 2 and len(results) == 2 and np.isfinite(summary["mean_return"])
    with pytest.raises(CheckpointError, match="neither"):
        load_policy(tmp_path)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_policy(tmp_path / "missing")


def test_corrupt_checkpoint_in_run_dir(pendulum_run, tmp_path):
    broken = tmp_path / "best.pt"
    broken.write_bytes((pendulum_run / "best.pt").read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="unreadable"):
        load_policy(tmp_path)


def test_a_policy_of_an_unknown_kind_is_refused_by_name(pendulum_run, tmp_path):
    payload = load_checkpoint(pendulum_run / "best.pt", require=("policy",))
    payload["policy"]["kind"] = "hopfield"
    save_checkpoint(tmp_path / "odd.pt", payload)
    with pytest.raises(CheckpointError, match="'hopfield' is not known; known: actor, q, recurrent"):
        load_policy(tmp_path / "odd.pt")
