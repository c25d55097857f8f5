"""Learning from demonstrations: dataset storage, the BC update, DAgger's labels, mixing and flights,
DAgger runs on the run skeleton and their resume."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import flipper_rl
from flipper_rl.agents.algorithms.dagger import DAgger, DAggerConfig
from flipper_rl.agents.imitation import DemoDataset, bc_epoch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import build_actor
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.protocol import Transition
from flipper_rl.depth_codec import decode_depth, encode_depth
from flipper_rl.sim.terrain.stairs import PRESETS, StairDistribution
from flipper_rl.storage import CheckpointError
from flipper_rl.training.config import make_config
from flipper_rl.training.run import train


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
    actor = build_actor(spec, 2, NetConfig())
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    rng = np.random.default_rng(0)
    first = bc_epoch(actor, opt, data, 16, rng)
    for _ in range(20):
        last = bc_epoch(actor, opt, data, 16, rng)
    assert last < first / 10


class _Recorder(torch.nn.Module):
    """An actor that remembers the depth it was shown (and learns a bias, so the optimiser has work)."""

    def __init__(self) -> None:
        super().__init__()
        self.bias = torch.nn.Parameter(torch.zeros(2))
        self.seen: list[torch.Tensor] = []

    def forward(self, obs):
        self.seen.append(obs["front_depth"].clone())
        return self.bias.expand(obs["front_depth"].shape[0], 2)


def test_bc_epochs_shift_the_depth_stacks_by_at_most_the_pad_and_reproducibly(env):
    spec = ObsSpec.from_space(env.observation_space)
    data = DemoDataset(spec, 2, capacity=8)
    obs, _ = env.reset(seed=0)
    for _ in range(8):
        data.add(obs, np.zeros(2, np.float32))
        obs, *_ = env.step(np.zeros(2, np.float32))
    runs = []
    for shift in (0, 2, 2):
        actor = _Recorder()
        bc_epoch(actor, torch.optim.SGD(actor.parameters(), lr=0.1), data, 8, np.random.default_rng(0), shift)
        runs.append(actor.seen[0])
    plain, shifted, again = runs
    order = np.random.default_rng(0).permutation(8)  # the epoch's minibatch order, as the epoch drew it
    assert torch.equal(plain, data.batch(order)[0]["front_depth"])  # no shift: the stored stacks
    assert not torch.equal(shifted, plain) and torch.equal(shifted, again)  # shifted, the same for one seed
    pad = torch.nn.functional.pad(plain, (2, 2, 2, 2), mode="replicate")
    windows = {(dy, dx) for dy in range(5) for dx in range(5)}
    for i in range(8):  # each sample one window of its padded stacks, every frame by the same offset
        assert any(torch.equal(shifted[i], pad[i, :, dy:dy + 34, dx:dx + 34]) for dy, dx in windows)


def test_bad_dagger_config():
    with pytest.raises(ValueError, match="beta_decay"):
        DAggerConfig(beta_decay=1.5)


def _agent(env, **overrides) -> DAgger:
    spec = ObsSpec.from_space(env.observation_space)
    return DAgger(DAggerConfig(**overrides), spec, env.action_space, np.random.SeedSequence(0))


def _drive(env, agent, steps):
    """Run ``steps`` steps the way the run skeleton does; returns (executed actions, labels stored)."""
    executed = []
    obs, _ = env.reset(seed=0, options=agent.begin_episode())
    for _ in range(steps):
        action = agent.act(obs, env.unwrapped)
        nxt, r, term, trunc, info = env.step(action)
        agent.observe(Transition(obs, action, r, nxt, term, trunc, info))
        executed.append(action)
        obs = nxt
    return np.array(executed), agent.dataset.actions[: agent.dataset.size].copy()


def test_dagger_stores_the_experts_label_not_the_executed_action(env):
    from flipper_rl.control.reference import ScriptedController

    agent = _agent(env, beta_decay=0.0, action_noise_std=0.3, standard_fraction=1.0)
    agent.iteration = 1  # beta = 0: the student drives every step
    executed, labels = _drive(env, agent, 8)
    expert, replay = ScriptedController(), gym.make(flipper_rl.ENV_ID, proprioception=True)
    obs, _ = replay.reset(seed=0, options={"stairs": PRESETS["standard"]})
    for action, label in zip(executed, labels, strict=True):
        np.testing.assert_allclose(label, expert.act(obs, replay.unwrapped), atol=1e-6)
        obs, *_ = replay.step(action)
    assert np.abs(executed - labels).max() > 0.05  # the two really differ here


@pytest.mark.parametrize(("iteration", "expected"), [(0, 1.0), (1, 0.5), (3, 0.125)])
def test_beta_mixing_follows_beta_decay_per_round(env, iteration, expected):
    agent = _agent(env, beta_decay=0.5, action_noise_std=0.0, standard_fraction=1.0)
    agent.iteration = iteration
    assert agent.beta == pytest.approx(expected)
    with torch.no_grad():  # a student that always says (-1, -1): far from any expert action
        agent.actor.out.weight.zero_()
        agent.actor.out.bias.fill_(-50.0)
    executed, labels = _drive(env, agent, 60)
    by_expert = np.all(np.isclose(executed, labels), axis=1)
    by_student = np.all(np.isclose(executed, -1.0), axis=1) & ~by_expert
    assert by_expert.sum() + by_student.sum() == 60
    assert by_expert.mean() == pytest.approx(expected, abs=0.2 if 0 < expected < 1 else 0.0)


def test_dagger_never_trains_on_held_out_flights(tmp_path):
    cfg = make_config("climb", sets=["iterations=1", "episodes_per_iteration=6", "epochs_per_iteration=1",
                                     "eval_episodes=1", "standard_fraction=0.5"])
    seen = []
    original = DAgger.observe

    def spy(self, t):
        if t.done:
            seen.append(t.info["stairs"])
        original(self, t)

    DAgger.observe = spy
    try:
        train(cfg, tmp_path / "run", progress=False)
    finally:
        DAgger.observe = original
    split = StairDistribution()
    assert len(seen) == 6 and PRESETS["standard"] in seen
    for stairs in seen:
        if stairs != PRESETS["standard"]:
            ratio = stairs.friction / (stairs.rise_m / stairs.tread_m)
            assert split.cell_parity(stairs.rise_m, stairs.tread_m, ratio) == 1  # 1 = a training cell


def test_dagger_run_resume_continues_and_missing_checkpoint_errors(tmp_path):
    sets = ["iterations=1", "episodes_per_iteration=1", "epochs_per_iteration=1", "eval_episodes=1",
            "batch_size=64"]
    first = train(make_config("climb", sets=sets), tmp_path / "run", progress=False)
    assert first["episodes"] == 1 and (tmp_path / "run" / "last.pt").is_file()
    second = train(make_config("climb", sets=[*sets, "iterations=2"]), tmp_path / "run", resume=True,
                   progress=False)
    assert second["episodes"] == 2 and second["steps"] > first["steps"]
    with pytest.raises(CheckpointError, match="neither"):
        train(make_config("climb", sets=sets), tmp_path / "nothing", resume=True, progress=False)
    with pytest.raises(ValueError, match="dagger needs"):
        # the preset's evaluation terrain emptied too, so that the agent's own check is the one reached
        cfg = make_config("climb", sets=["env_id=Pendulum-v1", "env_kwargs={}", "eval_env_kwargs={}"])
        train(cfg, tmp_path / "pend", progress=False)


def test_train_preset_climb_from_the_cli(tmp_path):
    from typer.testing import CliRunner

    from flipper_rl.cli.app import app

    runner = CliRunner()
    args = ["train", "--preset", "climb", "--out", str(tmp_path / "c"), "--set", "iterations=1",
            "--set", "episodes_per_iteration=1", "--set", "eval_episodes=1", "--set", "epochs_per_iteration=1"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "c" / "best.pt").is_file() and len(list((tmp_path / "c" / "evals").iterdir())) == 1
    again = runner.invoke(app, args)
    assert again.exit_code != 0 and "--resume" in again.output
    bad = runner.invoke(app, ["train", "--preset", "climb", "--out", str(tmp_path / "d"), "--set", "lr=-1"])
    assert bad.exit_code != 0 and "lr" in bad.output
    evaluated = runner.invoke(app, ["eval", "--policy", str(tmp_path / "c"), "--episodes", "1", "--json"])
    assert evaluated.exit_code == 0, evaluated.output
    resumed = runner.invoke(app, ["train", "--resume", str(tmp_path / "c"), "--set", "iterations=2"])
    assert resumed.exit_code == 0, resumed.output  # no --preset climb needed: config.json says it
