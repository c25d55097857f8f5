"""SB3 baselines logged like the project's runs, resumed, and run by the sweep."""

from __future__ import annotations

import numpy as np
import pytest

from flipper_rl.integrations.sb3.baseline import MODEL, SB3Config, sb3_config_from, train_sb3
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.sweep import load_sweep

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
