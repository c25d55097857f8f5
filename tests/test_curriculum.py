"""The curriculum over stair difficulty: the measure, the levels, promotion, seeding, the run config hook."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from flipper_rl import ENV_ID
from flipper_rl.cli.train import register
from flipper_rl.envs.flipper import FlipperStairsEnv
from flipper_rl.sim.terrain.stairs import PRESETS, StairDistribution, StairSpec
from flipper_rl.storage import LAST, load_checkpoint
from flipper_rl.training.config import RunConfig, make_config
from flipper_rl.training.curriculum import StairCurriculum, difficulty, level_thresholds, train_difficulty_cdf
from flipper_rl.training.envs import make_env
from flipper_rl.training.run import train

TRAIN = StairDistribution(split="train")


def _flight(rise=0.16, tread=0.30, ratio=1.19, steps=6) -> StairSpec:
    return StairSpec(num_steps=steps, rise_m=rise, tread_m=tread, friction=ratio * rise / tread)


class ScriptedEnd(FlipperStairsEnv):
    """The stairs env's class with one-step episodes whose success is scripted (no physics)."""

    def __init__(self, outcomes):
        super().__init__()
        self.outcomes = list(outcomes)
        self.flights = []

    def reset(self, *, seed=None, options=None):
        self.flights.append((options or {}).get("terrain", (options or {}).get("stairs")))
        return {}, {}

    def step(self, action):
        return {}, 0.0, True, False, {"goal_reached": self.outcomes.pop(0)}


def test_difficulty_rises_with_rise_falls_with_tread_and_friction():
    mid = _flight()
    assert difficulty(_flight(rise=0.19)) > difficulty(mid) > difficulty(_flight(rise=0.13))
    assert difficulty(_flight(tread=0.26)) > difficulty(mid) > difficulty(_flight(tread=0.34))
    assert difficulty(_flight(ratio=1.10)) > difficulty(mid) > difficulty(_flight(ratio=1.28))
    assert difficulty(_flight(steps=3)) == pytest.approx(difficulty(_flight(steps=10)))  # steps do not count
    assert difficulty(_flight(0.12, 0.35, 1.30)) == pytest.approx(0.0, abs=1e-9)  # the easiest corner
    assert difficulty(_flight(0.20, 0.25, 1.08)) == pytest.approx(1.0, abs=1e-9)  # the hardest
    assert difficulty(_flight(0.24, 0.30, 1.19)) == difficulty(_flight(0.20, 0.30, 1.19))  # clipped to the range
    assert 0.0 < difficulty(PRESETS["standard"]) < 1.0


def test_levels_are_quantiles_of_the_training_flights():
    rng = np.random.default_rng(0)
    draws = np.array([difficulty(TRAIN.sample(rng)) for _ in range(2000)])
    thresholds = level_thresholds(4)
    assert thresholds[-1] == np.inf and list(thresholds[:-1]) == sorted(thresholds[:-1])
    for k, t in enumerate(thresholds[:-1]):
        assert train_difficulty_cdf(t) == pytest.approx((k + 1) / 4, abs=1e-9)
        assert np.mean(draws <= t) == pytest.approx((k + 1) / 4, abs=0.04)


def test_level_0_draws_only_easy_train_flights_and_the_top_level_the_whole_train_split():
    env = StairCurriculum(FlipperStairsEnv(), levels=4)
    rng = np.random.default_rng(1)
    for level in range(4):
        flights = [env.draw(rng, level) for _ in range(200)]
        assert all(TRAIN.cell_parity(f.rise_m, f.tread_m, f.friction * f.tread_m / f.rise_m) == 1
                   for f in flights)  # never a held-out flight
        assert max(difficulty(f) for f in flights) <= env.thresholds[level]
    # the top level is the training distribution itself, draw for draw
    a, b = np.random.default_rng(2), np.random.default_rng(2)
    assert [env.draw(a, 3) for _ in range(50)] == [TRAIN.sample(b) for _ in range(50)]
    easy = [difficulty(env.draw(rng, 0)) for _ in range(200)]
    assert max(easy) <= level_thresholds(4)[0] < max(difficulty(TRAIN.sample(rng)) for _ in range(200))


def test_promotion_after_a_full_window_of_successes():
    env = StairCurriculum(ScriptedEnd([True] * 3 + [False] + [True] * 2 + [True] * 20), levels=3, window=4,
                          promote_at=0.75)
    levels = []
    for _ in range(10):
        _, info = env.reset(seed=0)
        _, _, _, _, end = env.step(np.zeros(2))
        assert end["curriculum_level"] == info["curriculum_level"]  # the level the episode was played at
        levels.append(info["curriculum_level"])
    # 3 of 4 = 0.75 promotes after episode 4; a new window of 4 after that; never past the top
    assert levels == [0, 0, 0, 0, 1, 1, 1, 1, 2, 2]
    assert env.curriculum_state == {"level": 2, "results": [True, True]}


def test_demotion_under_demote_at_and_chosen_flights_do_not_count():
    env = StairCurriculum(ScriptedEnd([False] * 9), levels=4, window=2, promote_at=0.9, demote_at=0.5,
                          start_level=2)
    levels = []
    for i in range(9):
        options = {"stairs": PRESETS["standard"]} if i == 2 else None
        _, info = env.reset(seed=i, options=options)
        env.step(np.zeros(2))
        levels.append(info["curriculum_level"])
    assert env.unwrapped.flights[2] is PRESETS["standard"]  # passed through unchanged, and not counted
    assert all(isinstance(f, StairSpec) for f in env.unwrapped.flights)
    assert levels == [2, 2, 1, 1, 1, 0, 0, 0, 0]  # never under 0


def test_hard_share_draws_that_share_from_the_hardest_train_flights():
    env = StairCurriculum(FlipperStairsEnv(), levels=4, start_level=0, hard_share=0.5, hard_fraction=0.25)
    assert train_difficulty_cdf(env.hard_threshold) == pytest.approx(0.75, abs=1e-9)
    rng = np.random.default_rng(3)
    flights = [env.draw(rng) for _ in range(600)]
    assert all(TRAIN.cell_parity(f.rise_m, f.tread_m, f.friction * f.tread_m / f.rise_m) == 1
               for f in flights)  # never a held-out flight
    d = np.array([difficulty(f) for f in flights])
    hard, easy = d >= env.hard_threshold, d <= env.thresholds[0]
    assert np.all(hard | easy)  # level 0's flights or hard ones, nothing between
    assert hard.mean() == pytest.approx(0.5, abs=0.06)
    # at the top level the other half is the whole distribution: a quarter of it is hard too
    top = StairCurriculum(FlipperStairsEnv(), levels=4, start_level=3, hard_share=0.5, hard_fraction=0.25)
    d_top = np.array([difficulty(top.draw(rng)) for _ in range(600)])
    assert np.mean(d_top >= top.hard_threshold) == pytest.approx(0.5 + 0.5 * 0.25, abs=0.06)


def test_no_hard_share_draws_as_without_one():
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    plain = StairCurriculum(FlipperStairsEnv(), levels=4, start_level=1)
    with_field = StairCurriculum(FlipperStairsEnv(), levels=4, start_level=1, hard_share=0.0, hard_fraction=0.5)
    assert [plain.draw(a) for _ in range(30)] == [with_field.draw(b) for _ in range(30)]


def test_same_seed_same_flights():
    def flights(seed):
        env = StairCurriculum(ScriptedEnd([False] * 6), levels=4, start_level=1)
        env.reset(seed=seed)
        for _ in range(5):
            env.step(np.zeros(2))
            env.reset()  # unseeded: goes on from the curriculum's own generator
        return env.unwrapped.flights

    assert flights(7) == flights(7)
    assert flights(7) != flights(8)


@pytest.mark.parametrize(("kwargs", "named"), [
    ({"levels": 1}, "levels=1"), ({"levels": 2.5}, "levels=2.5"), ({"levels": 21}, "levels=21"),
    ({"window": 0}, "window=0"), ({"promote_at": 0.0}, "promote_at=0.0"), ({"promote_at": 1.5}, "promote_at=1.5"),
    ({"promote_at": float("nan")}, "promote_at=nan"), ({"demote_at": 0.8}, "demote_at=0.8"),
    ({"start_level": 4}, "start_level=4"), ({"start_level": -1}, "start_level=-1"),
    ({"hard_share": 1.5}, "hard_share=1.5"), ({"hard_share": -0.1}, "hard_share=-0.1"),
    ({"hard_fraction": 0.0}, "hard_fraction=0.0"), ({"hard_fraction": 2}, "hard_fraction=2"),
    ({"distribution": StairDistribution(split="heldout")}, "split='heldout'"),
    ({"distribution": "train"}, "distribution='train'"),
])
def test_bad_parameters_are_refused_by_name(kwargs, named):
    with pytest.raises(ValueError, match="allowed") as exc:
        StairCurriculum(FlipperStairsEnv(), **kwargs)
    assert named in str(exc.value)


def test_other_envs_are_refused():
    with pytest.raises(ValueError, match="stairs env.*not PendulumEnv"):
        StairCurriculum(gym.make("Pendulum-v1"))


def test_real_env_steps_through_the_wrapper():
    env = StairCurriculum(gym.make(ENV_ID, max_episode_steps=3), levels=4, window=5)
    _, info = env.reset(seed=3)
    spec = env.unwrapped.stairs
    assert spec == StairCurriculum(FlipperStairsEnv(), levels=4).draw(np.random.default_rng([0x5C0C, 3]))
    assert info["curriculum_level"] == 0 and info["curriculum_difficulty"] == difficulty(spec)
    assert info["curriculum_difficulty"] <= level_thresholds(4)[0] and info["terrain"] == spec
    for _ in range(3):
        obs, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert env.observation_space.contains(obs)
    assert truncated and not terminated and info["curriculum_level"] == 0
    assert env.curriculum_state == {"level": 0, "results": [False]}  # a truncated episode counts


def test_run_config_curriculum_reaches_the_training_env_only():
    cfg = make_config(algo="td3", sets=["curriculum=true", 'env_kwargs={"terrain": "train"}',
                                        'eval_env_kwargs={"terrain": "heldout"}', 'curriculum_kwargs={"window": 7}'])
    assert cfg.env.curriculum and cfg.env.curriculum_kwargs == {"window": 7}
    assert RunConfig.from_json(json.loads(json.dumps(cfg.to_json()))) == cfg  # config.json round-trips it
    train_env, eval_env = make_env(cfg.env), make_env(cfg.env, evaluation=True)
    assert isinstance(train_env, StairCurriculum) and train_env.params.window == 7
    chain = [eval_env]
    while hasattr(chain[-1], "env"):
        chain.append(chain[-1].env)
    assert not any(isinstance(e, StairCurriculum) for e in chain) and eval_env.unwrapped.terrain == "heldout"
    assert not isinstance(make_env(replace(cfg.env, curriculum=False, curriculum_kwargs={})), StairCurriculum)


@pytest.mark.parametrize(("sets", "named"), [
    (["env_id=Pendulum-v1", "curriculum=true"], "env_id='Pendulum-v1'"),
    (['env_kwargs={"terrain": "heldout"}', "curriculum=true"], "terrain='heldout'"),
    (['curriculum_kwargs={"window": 5}'], "curriculum=False"),
    (["curriculum=true", 'curriculum_kwargs={"windw": 5}'], "'windw'"),
    (["curriculum=true", 'curriculum_kwargs={"promote_at": 2}'], "promote_at=2"),
    (["curriculum=maybe"], "'maybe'"),
])
def test_run_config_refusals_name_the_value(sets, named):
    with pytest.raises(ValueError, match="curriculum") as exc:
        make_config(algo="td3", sets=sets)
    assert named in str(exc.value)


def _levels(run):
    with open(run / "metrics.csv", newline="") as f:
        return [float(r[2]) for r in csv.reader(f) if r[1] == "train/curriculum_level"]


def test_each_vector_worker_keeps_its_own_level():
    envs = gym.vector.AsyncVectorEnv(
        [lambda: StairCurriculum(gym.make(ENV_ID, max_episode_steps=2), levels=4, window=3)] * 2,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    try:
        envs.set_attr("curriculum_state", [{"level": 1, "results": []}, {"level": 3, "results": [True]}])
        _, info = envs.reset(seed=[5, 6])
        assert info["curriculum_level"].tolist() == [1, 3]
        assert info["curriculum_difficulty"][0] <= level_thresholds(4)[1]
        for _ in range(2):
            _, _, _, truncated, info = envs.step(np.zeros((2, 2), np.float32))
        assert truncated.all() and info["final_info"]["curriculum_level"].tolist() == [1, 3]
        assert envs.get_attr("curriculum_state") == ({"level": 1, "results": [False]},
                                                     {"level": 3, "results": [True, False]})
    finally:
        envs.close()


def test_a_vector_run_saves_every_workers_level_and_resumes_from_it(tmp_path):
    cfg = make_config(algo="td3", overrides={
        "curriculum": True, "env_kwargs": {"terrain": "train"}, "max_episode_steps": 4, "num_envs": 2,
        "curriculum_kwargs": {"levels": 3, "window": 1, "promote_at": 0.9, "demote_at": 0.5, "start_level": 2},
        "total_steps": 16, "eval_episodes": 0, "learning_starts": 1000, "batch_size": 4, "buffer_size": 64,
        "hidden": (8,), "conv_filters": (2,), "vector_dim": 4})
    run = tmp_path / "run"
    train(cfg, run, progress=False)
    assert load_checkpoint(run / LAST)["curriculum"] == [{"level": 0, "results": []}] * 2
    assert _levels(run) == [2, 2, 1, 1]  # two episodes per worker, each demoted after each
    train(replace(cfg, loop=replace(cfg.loop, total_steps=24)), run, resume=True, progress=False)
    assert _levels(run) == [2, 2, 1, 1, 0, 0]  # one more episode each, at the saved level (not start_level)


def test_cli_run_logs_the_level_and_resume_keeps_it(tmp_path):
    """A tiny ``flipper-rl train --set curriculum=true``: 5-step episodes never succeed, so with demotion
    the level falls every 2 episodes; the resumed run goes on from the saved level, not from the start."""
    app, bench = typer.Typer(), typer.Typer()
    app.add_typer(bench, name="bench")
    register(app, bench)
    run = tmp_path / "run"
    sets = ["curriculum=true", 'env_kwargs={"terrain": "train"}', "max_episode_steps=5",
            'curriculum_kwargs={"levels": 4, "window": 2, "promote_at": 0.9, "demote_at": 0.5, "start_level": 3}',
            "eval_episodes=0", "learning_starts=1000", "batch_size=4", "buffer_size=64", "hidden=8",
            "conv_filters=2", "vector_dim=4", "checkpoint_every=10"]
    common = [a for s in sets for a in ("--set", s)] + ["--no-progress"]
    res = CliRunner().invoke(app, ["train", "--algo", "td3", "--total-steps", "20", "--out", str(run), *common])
    assert res.exit_code == 0, res.output
    assert json.loads((run / "config.json").read_text())["env"]["curriculum"] is True
    res = CliRunner().invoke(app, ["train", "--resume", str(run), "--total-steps", "40", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert _levels(run) == [3, 3, 2, 2, 1, 1, 0, 0]
