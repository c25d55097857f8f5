"""Learning curves over seeds: grouping by seed suffix, bands, both x axes."""

from __future__ import annotations

import pytest

from flipper_rl.experiments.curves import group_name, group_style, plot_curves
from flipper_rl.training.logger import RunLogger


def _run(path, scale):
    logger = RunLogger(path, tensorboard=False)
    for i, step in enumerate((100, 200, 300)):
        logger.log(step, {"eval/success_rate": scale * i / 2, "eval/return": scale * step, "perf/wall_s": 10.0 * i})
    logger.close()
    return path


def test_seeds_group_and_plot(tmp_path):
    runs = [_run(tmp_path / f"sac_s{i}", 1.0 - 0.1 * i) for i in range(3)] + [_run(tmp_path / "td3", 0.5)]
    assert {group_name(r) for r in runs} == {"sac", "td3"}
    assert group_name(tmp_path / "x_seed12") == "x" and group_name(tmp_path / "s0") == "s0"
    out = plot_curves(runs, tmp_path / "c.png")
    assert out.stat().st_size > 10_000
    with pytest.raises(ValueError, match="eval/bogus"):
        plot_curves(runs, tmp_path / "d.png", metrics=("eval/bogus",))
    with pytest.raises(ValueError, match="at least one"):
        plot_curves([], tmp_path / "e.png")


def test_group_styles_stay_distinct_past_the_colour_cycle():
    # The benchmark figure draws 12 settings: with colours alone the 11th repeated the 1st.
    styles = [group_style(i) for i in range(40)]
    assert len(set(styles)) == 40
    assert group_style(0)[0] == group_style(10)[0] and group_style(0) != group_style(10)
