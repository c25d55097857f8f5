"""A run's own evaluations on several terrains (``eval_also_terrains``): each terrain scored on the same
episodes, the best snapshot judged on the worst of them, a terrain the env refuses refused before the run
writes anything."""

from __future__ import annotations

import dataclasses

import pytest

from flipper_rl.control.evaluation import evaluate_env
from flipper_rl.control.reference import ConstantController, ScriptedController
from flipper_rl.storage import BEST, EVALS, load_checkpoint
from flipper_rl.training.config import EnvConfig, make_config
from flipper_rl.training.envs import make_env
from flipper_rl.training.evaluation import RunEvaluator
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train


def _env_cfg(**changes) -> EnvConfig:
    return dataclasses.replace(EnvConfig(env_kwargs={"terrain": "train"}, eval_env_kwargs={"terrain": "standard"},
                                         reward="shaped"), **changes)


def test_each_terrain_is_scored_as_its_own_eval_env_and_the_key_is_the_worst():
    cfg = _env_cfg(eval_also_terrains=("heldout",))
    evaluator = RunEvaluator(cfg)
    try:
        assert evaluator.envs["heldout"].unwrapped.distribution.split == "heldout"
        assert evaluator.envs[""].unwrapped.distribution.split == "all"  # standard: its own flight
        for controller in (ScriptedController(), ConstantController(0.0, 0.0)):
            main, also, key = evaluator.evaluate(controller, 2, 123)
            alone = make_env(dataclasses.replace(cfg, eval_env_kwargs={"terrain": "heldout"}), evaluation=True)
            try:
                expected = evaluate_env(alone, controller, 2, 123)[0]
            finally:
                alone.close()
            assert also["heldout"]["success_rate"] == expected["success_rate"]
            assert also["heldout"]["mean_return"] == pytest.approx(expected["mean_return"])
            worst = min(main["success_rate"], expected["success_rate"])
            assert key[0] == worst and key[2] == main["mean_return"]
    finally:
        evaluator.close()


def test_on_the_terrain_env_a_flight_up_beside_it_runs_in_the_ascents_150_steps():
    from flipper_rl import ENV_ID, TERRAIN_ENV_ID

    cfg = _env_cfg(env_id=TERRAIN_ENV_ID, env_kwargs={"terrain": "multi-train"},
                   eval_env_kwargs={"terrain": "mixed-heldout"}, eval_also_terrains=("heldout", "curb-heldout"))
    evaluator = RunEvaluator(cfg)
    try:
        limits = {name: (env.spec.id, env.spec.max_episode_steps) for name, env in evaluator.envs.items()}
    finally:
        evaluator.close()
    assert limits == {"": (TERRAIN_ENV_ID, 400), "heldout": (ENV_ID, 150), "curb-heldout": (TERRAIN_ENV_ID, 400)}


def test_without_terrains_beside_it_the_key_is_the_eval_envs_own():
    evaluator = RunEvaluator(_env_cfg())
    try:
        main, also, key = evaluator.evaluate(ScriptedController(), 1, 5)
        assert also == {} and key == [main["success_rate"], -main["flip_rate"], main["mean_return"]]
    finally:
        evaluator.close()


def test_a_terrain_the_env_refuses_is_refused_before_the_run_writes_anything(tmp_path):
    cfg = make_config("fast", overrides=dict(env_id="Pendulum-v1", total_steps=50, eval_also_terrains=("heldout",)))
    with pytest.raises(ValueError, match="terrain"):
        train(cfg, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()


def test_a_run_logs_every_terrain_and_keeps_the_terrains_in_its_snapshots(tmp_path):
    cfg = make_config("fast", overrides=dict(
        env_kwargs={"terrain": "train"}, eval_env_kwargs={"terrain": "standard"}, eval_also_terrains=("heldout",),
        total_steps=60, learning_starts=20, batch_size=8, eval_every=30, eval_episodes=1, checkpoint_every=30,
        log_every=20, conv_filters=(2,), hidden=(8,), vector_dim=4, buffer_size=100, torch_threads=1,
        max_episode_steps=20))
    train(cfg, tmp_path / "run", progress=False)
    metrics = read_metrics(tmp_path / "run")
    assert "eval/heldout/success_rate" in metrics and "eval/success_rate" in metrics
    snapshots = sorted((tmp_path / "run" / EVALS).glob("step_*.pt"))
    assert snapshots and all("heldout" in load_checkpoint(p)["eval_also"] for p in snapshots)
    assert "eval_also" in load_checkpoint(tmp_path / "run" / BEST)
