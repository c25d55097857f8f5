"""The flipper-rl eval / video / bench env commands."""

import json
from dataclasses import replace

import pytest
from typer.testing import CliRunner

from flipper_rl.cli.app import app
from flipper_rl.sim.terrain.stairs import PRESETS

runner = CliRunner()
BELT_SPEED_MPS = 0.2
"""The env's default belt speed, which ``flipper-rl eval`` uses."""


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


def test_eval_null_time_when_no_success():
    result = runner.invoke(app, ["eval", "--policy", "flat", "--episodes", "1", "--num-steps", "3",
                                 "--rise-m", "0.19", "--json"])
    assert result.exit_code == 0, result.output
    summary = _last_json(result.output)
    assert summary["success_rate"] == 0.0 and summary["mean_time_to_goal_s"] is None


def test_eval_terrain_overrides_reach_the_env():
    """--rise-m and --num-steps change the flight that is climbed.

    Flat flippers climb 4 cm steps but jam at the standard 17 cm riser, so success shows the rise
    arrived; the time to the goal, at the 0.2 m/s belt speed, shows 2 steps (2.2 m to the goal
    line, 11 s) and not the standard 6 (3.4 m, 17 s).
    """
    result = runner.invoke(app, ["eval", "--policy", "flat", "--episodes", "1", "--num-steps", "2",
                                 "--rise-m", "0.04", "--json"])
    assert result.exit_code == 0, result.output
    summary = _last_json(result.output)
    assert summary["success_rate"] == 1.0
    stairs = replace(PRESETS["standard"], num_steps=2, rise_m=0.04)
    # The start jitters by up to 0.1 m (0.5 s); the climb slows the robot a little.
    assert summary["mean_time_to_goal_s"] == pytest.approx(stairs.goal_x / BELT_SPEED_MPS, abs=1.5)


@pytest.mark.parametrize("args, message", [
    (["--policy", "teleport"], "teleport"),
    (["--rise-m", "-0.1"], "--rise-m=-0.1"),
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


def test_a_policy_of_the_passenger_chair_runs_there_unless_env_names_another(exported_levers):
    """Without --env, a policy trained on flipper_rl/PassengerChair-v0 (checkpoint or export) is evaluated
    in that id: its robot, its levers and the 1.25 ms step of the ride figures; --env still wins."""
    checkpoint = exported_levers[1].parent / "policy.pt"  # the fixture's checkpoint, beside its export
    for policy in (str(checkpoint), str(exported_levers[1])):
        result = runner.invoke(app, ["eval", "--policy", policy, "--terrain", "curb-up", "--episodes", "1", "--json"])
        assert result.exit_code == 0, result.output
        assert "on curb-up (flipper_rl/PassengerChair-v0)" in result.output
        assert _last_json(result.output)["env"] == "flipper_rl/PassengerChair-v0"
    result = runner.invoke(app, ["eval", "--policy", str(checkpoint), "--terrain", "curb-up", "--episodes", "1",
                                 "--env", "flipper_rl/FlipperTerrain-v0", "--json"])
    assert result.exit_code == 0, result.output
    assert _last_json(result.output)["env"] == "flipper_rl/FlipperTerrain-v0"


def test_bench_env_times_the_runahead_envs_beside_the_lockstep_ones():
    from flipper_rl.bench.env import bench_vector_env

    result = bench_vector_env(num_envs=2, steps=20, repeats=1, kinds=("threads", "runahead"), lag=2)
    assert result["lag"] == 2 and set(result) >= {"threads", "runahead", "single_env_steps_per_s"}
    assert result["runahead"]["steps_per_s"] > 0 and result["best"] in ("threads", "runahead")
    with pytest.raises(ValueError, match=r"lag=0.*allowed"):
        bench_vector_env(num_envs=2, steps=20, repeats=1, kinds=("runahead",), lag=0)


def test_bench_env_lag_needs_envs():
    result = runner.invoke(app, ["bench", "env", "--lag", "2"])
    assert result.exit_code == 2 and "--lag applies to --envs N with N > 1" in result.output
