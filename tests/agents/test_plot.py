"""Paper-style figures from run logs."""

from __future__ import annotations

import numpy as np
import pytest

from flipper_rl.experiments.curves import band, group_runs
from flipper_rl.experiments.plot import plot_runs
from flipper_rl.training.logger import RunLogger, read_metrics


def _fake_run(path, scale):
    logger = RunLogger(path, tensorboard=False)
    for step in range(100, 1100, 100):
        logger.log(step, {"losses/critic": scale / step, "losses/q_mean": -step * scale,
                          "charts/episode_return": step * scale, "charts/success": step > 500})
    logger.log(1000, {"eval/return": 5.0, "eval/success": 1.0})
    logger.close()


def test_plot_two_runs(tmp_path):
    a, b = tmp_path / "2d", tmp_path / "3d"
    _fake_run(a, 1.0)
    _fake_run(b, 2.0)
    out = plot_runs([a, b], tmp_path / "fig" / "runs.png")
    assert out.is_file() and out.stat().st_size > 10_000
    steps, values = read_metrics(a)["train/critic_loss"]  # old key names map to today's
    assert list(steps) == list(range(100, 1100, 100)) and values[0] == pytest.approx(0.01)


def test_logger_resume_truncates_later_rows(tmp_path):
    _fake_run(tmp_path, 1.0)
    RunLogger(tmp_path, resume_step=500, tensorboard=False).close()
    assert max(read_metrics(tmp_path)["train/critic_loss"][0]) == 500


def test_plot_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="metrics.csv"):
        plot_runs([tmp_path], tmp_path / "x.png")
    with pytest.raises(ValueError, match="needs at least one run directory"):
        plot_runs([], tmp_path / "x.png")
    _fake_run(tmp_path / "a", 1.0)
    with pytest.raises(ValueError, match="labels must match run_dirs"):
        plot_runs([tmp_path / "a"], tmp_path / "x.png", labels=["a", "b"])
    assert not (tmp_path / "x.png").exists()


def test_seeds_of_one_setting_are_one_band(tmp_path):
    runs = [tmp_path / n for n in ("sac_s0", "sac_s1", "td3_s0")]
    for i, run in enumerate(runs):
        _fake_run(run, 1.0 + i)
    assert group_runs(runs) == {"sac": runs[:2], "td3": runs[2:]}
    assert group_runs(runs, ["x", "x", "y"]) == {"x": runs[:2], "y": runs[2:]}
    out = plot_runs(runs, tmp_path / "bands.png")
    assert out.stat().st_size > 10_000


def test_band_is_mean_and_spread_of_the_seeds_still_running():
    # seed a evaluated at 0, 10, 20; seed b only up to 10 (it stopped earlier)
    grid, mean, lo, hi = band([np.array([0.0, 10.0, 20.0]), np.array([0.0, 10.0])],
                              [np.array([0.0, 1.0, 2.0]), np.array([2.0, 3.0])])
    assert list(grid) == [0.0, 10.0, 20.0]
    assert list(mean) == [1.0, 2.0, 2.0] and list(lo) == [0.0, 1.0, 2.0] and list(hi) == [2.0, 3.0, 2.0]


def test_band_starts_where_every_seed_has_been_evaluated():
    # seed a first evaluated at step 5,009 (success 1.0), seed b at 5,077 (0.0): no point where only a counts
    grid, mean, lo, hi = band([np.array([5009.0, 10052.0]), np.array([5077.0, 10024.0])],
                              [np.array([1.0, 0.0]), np.array([0.0, 1.0])])
    assert grid[0] == 5077.0 and list(grid) == [5077.0, 10024.0, 10052.0]
    assert lo[0] == 0.0 and hi[0] == np.interp(5077.0, [5009.0, 10052.0], [1.0, 0.0])
