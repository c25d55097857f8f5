"""``flipper-rl report`` on a partly finished sweep: the table counts what is done, the figure draws
every run that has evaluated and names the ones it leaves out."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flipper_rl.experiments.report import report
from flipper_rl.experiments.sweep import FINAL_EVAL


def _run(sweep: Path, name: str, evals: list[tuple[int, float]], final: float | None = None) -> Path:
    """A run directory as training leaves it: a config, a metrics log, maybe a final evaluation."""
    run = sweep / name
    run.mkdir(parents=True)
    (run / "config.json").write_text("{}")
    rows = ["step,key,value,wall_time", "100,train/return,1.0,1000.0", "100,perf/wall_s,10.0,1000.0"]
    for step, success in evals:
        t = 1000 + step
        rows += [f"{step},eval/success_rate,{success},{t}", f"{step},eval/return,{100 * success},{t}",
                 f"{step},perf/wall_s,{step / 10},{t}"]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    if final is not None:
        stats = {"success_rate": final, "flip_rate": 0.0, "mean_time_to_goal_s": 20.0, "mean_return": 1.0,
                 "mean_sq_gyro": 0.01}
        (run / FINAL_EVAL).write_text(json.dumps({"steps": 1000, "wall_s": 60.0, "eval": {"standard": stats}}))
    return run


def test_a_run_without_an_evaluation_is_left_out_of_the_figure_and_named(tmp_path):
    sweep = tmp_path / "sweep"
    _run(sweep, "sac_s0", [(500, 0.2), (1000, 1.0)], final=1.0)
    _run(sweep, "sac_s1", [])  # just started: nothing evaluated yet
    figure = tmp_path / "curves.png"
    table = report(sweep, figure=figure)
    assert figure.is_file() and figure.stat().st_size > 0
    assert "| sac | 1 / 2 | 1.00 |" in table
    assert "1000 (1/2 seeds)" in table  # the first evaluation at 0.95 or more
    assert table.splitlines()[-1] == "(not in the figure yet, no evaluation logged: sac_s1)"


def test_every_run_evaluated_draws_the_figure_without_a_note(tmp_path):
    sweep = tmp_path / "sweep"
    _run(sweep, "sac_s0", [(500, 0.2)], final=0.2)
    _run(sweep, "sac_s1", [(500, 0.4)], final=0.4)
    table = report(sweep, figure=tmp_path / "curves.png")
    assert (tmp_path / "curves.png").is_file()
    assert "not in the figure" not in table and "no figure" not in table
    assert "| sac | 2 / 2 | 0.30 (0.20-0.40) |" in table


def test_no_evaluation_anywhere_says_so_instead_of_drawing(tmp_path):
    sweep = tmp_path / "sweep"
    _run(sweep, "sac_s0", [])
    figure = tmp_path / "curves.png"
    table = report(sweep, figure=figure)
    assert not figure.exists()
    assert table.splitlines()[-1] == "(no figure: no run has logged an evaluation yet)"


def test_an_empty_sweep_directory_is_refused(tmp_path):
    with pytest.raises(ValueError, match="holds no run directory"):
        report(tmp_path)
