"""The flipper-rl eval / video / bench env commands."""

import json

import pytest
from typer.testing import CliRunner

from flipper_rl.cli import app

runner = CliRunner()


def _last_json(output: str) -> dict:
    return json.loads(output.strip().splitlines()[-1])


def test_eval_json_has_the_documented_fields():
    result = runner.invoke(app, ["eval", "--policy", "scripted", "--episodes", "2", "--json"])
    assert result.exit_code == 0, result.output
    summary = _last_json(result.output)
    for key in ("episodes", "success_rate", "flip_rate", "mean_return", "mean_climbed_fraction",
                "mean_time_to_goal_s", "mean_sq_gyro"):
        assert key in summary
    assert summary["episodes"] == 2 and summary["success_rate"] == 1.0
    assert "success rate" in result.output


def test_eval_terrain_overrides_and_null_time_when_no_success():
    result = runner.invoke(app, ["eval", "--policy", "flat", "--episodes", "1", "--num-steps", "3",
                                 "--rise-m", "0.19", "--json"])
    assert result.exit_code == 0, result.output
    assert _last_json(result.output)["mean_time_to_goal_s"] is None


@pytest.mark.parametrize("args, message", [
    (["--policy", "teleport"], "teleport"),
    (["--rise-m", "-0.1"], "rise_m"),
    (["--terrain", "moon"], "moon"),
    (["--terrain", "random", "--friction", "0.7"], "cannot be used"),
])
def test_eval_bad_input_is_a_clear_error(args, message):
    result = runner.invoke(app, ["eval", "--episodes", "1", *args])
    assert result.exit_code != 0
    assert message in result.output


def test_video_writes_a_gif(tmp_path):
    out = tmp_path / "climb.gif"
    result = runner.invoke(app, ["video", "--policy", "scripted", "--out", str(out), "--num-steps", "1",
                                 "--width", "160", "--height", "120"])
    if result.exit_code != 0 and "OpenGL" in str(result.exception):  # pragma: no cover
        pytest.skip("no OpenGL context")
    assert result.exit_code == 0, result.output
    assert out.stat().st_size > 10_000
    assert "reached the goal" in result.output


def test_video_rejects_unknown_format(tmp_path):
    result = runner.invoke(app, ["video", "--out", str(tmp_path / "climb.avi")])
    assert result.exit_code != 0 and ".mp4 or .gif" in result.output
