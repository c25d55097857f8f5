"""SB3 baselines logged like the project's runs, resumed, and run by the sweep."""

from __future__ import annotations

import sys
import types
import zipfile

import numpy as np
import pytest

from flipper_rl.experiments.sweep_spec import load_sweep
from flipper_rl.integrations.sb3.baseline import MODEL, SB3Config, sb3_config_from, train_sb3
from flipper_rl.training.logger import read_metrics

TINY = dict(algo="SAC", env_id="Pendulum-v1", env_kwargs={}, eval_env_kwargs={}, eval_every=100, eval_episodes=1,
            learning_starts=50, net_arch=(16,), vector_dim=8, buffer_size=1000)


def test_a_baseline_logs_the_project_metrics_and_resumes(tmp_path):
    first = train_sb3(SB3Config(total_steps=200, **TINY), tmp_path)
    assert first["steps"] == 200 and (tmp_path / MODEL).is_file()
    second = train_sb3(SB3Config(total_steps=300, **TINY), tmp_path)  # continue the same run
    assert second["steps"] == 300
    steps, returns = read_metrics(tmp_path)["eval/return"]
    assert steps.tolist() == [100, 200, 300] and np.all(np.isfinite(returns))
    assert "perf/wall_s" in read_metrics(tmp_path)


def test_a_model_saved_before_the_extractor_moved_still_resumes(tmp_path, monkeypatch):
    """A model.zip written while the extractor lived at flipper_rl.sb3 (it pickles the class by module
    path, and that module is gone) continues."""
    from stable_baselines3 import SAC

    from flipper_rl.integrations.sb3 import extractor

    old = types.ModuleType("flipper_rl.sb3")

    class FlipperFeaturesExtractor(extractor.FlipperFeaturesExtractor):  # pickled as flipper_rl.sb3's class
        pass

    FlipperFeaturesExtractor.__module__ = old.__name__
    FlipperFeaturesExtractor.__qualname__ = "FlipperFeaturesExtractor"
    old.FlipperFeaturesExtractor = FlipperFeaturesExtractor
    with monkeypatch.context() as before_the_move:
        before_the_move.setitem(sys.modules, old.__name__, old)
        before_the_move.setattr(extractor, "FlipperFeaturesExtractor", FlipperFeaturesExtractor)
        assert train_sb3(SB3Config(total_steps=100, **TINY), tmp_path)["steps"] == 100
    assert b"flipper_rl.sb3" in zipfile.ZipFile(tmp_path / MODEL).read("data")
    with pytest.raises(ModuleNotFoundError, match="flipper_rl.sb3"):
        SAC.load(tmp_path / MODEL)  # what a plain load does with it
    resumed = train_sb3(SB3Config(total_steps=200, **TINY), tmp_path)
    assert resumed["steps"] == 200
    assert type(resumed["model"].model.policy.actor.features_extractor) is extractor.FlipperFeaturesExtractor


def test_the_extractor_is_exported_by_the_package_on_first_use():
    from flipper_rl.integrations.sb3 import FlipperFeaturesExtractor
    from flipper_rl.integrations.sb3.extractor import FlipperFeaturesExtractor as defined

    assert FlipperFeaturesExtractor is defined


@pytest.mark.parametrize("bad, message", [
    (dict(algo="A2C"), "algo"), (dict(total_steps=0), "total_steps"), (dict(net_arch=()), "net_arch"),
])
def test_bad_baseline_settings_are_refused_by_name(bad, message):
    with pytest.raises(ValueError, match=message):
        SB3Config(**{**TINY, **bad})


def test_the_sweep_takes_sb3_runs(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('[sweep]\nseeds = [2]\n[[runs]]\nname = "ppo"\nsb3 = "PPO"\nset = {total_steps = 1000}\n')
    (run,) = load_sweep(spec, tmp_path / "out").runs
    cfg = run.config()
    assert cfg.algo == "PPO" and cfg.seed == 2 and cfg.total_steps == 1000 and run.out.name == "ppo_s2"
    spec.write_text('[[runs]]\nname = "x"\nsb3 = "PPO"\nset = {actor_lr = 1}\n')
    with pytest.raises(ValueError, match="actor_lr"):
        load_sweep(spec, tmp_path / "out")
    assert sb3_config_from({"kind": "sb3", "net_arch": [8, 8]}).net_arch == (8, 8)
