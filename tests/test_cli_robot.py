"""The robot options of the command line: flipper-rl robots, --robot and its passenger, and the refusal
of a learned policy on another robot than it was trained on."""

import json

import pytest
from typer.testing import CliRunner

from flipper_rl.agents.policies.load import controller_factory, load_controller, own_robot_kwargs
from flipper_rl.cli.app import app
from flipper_rl.sim.robot_description import robot_presets

runner = CliRunner()


def _last_json(output: str) -> dict:
    return json.loads(output.strip().splitlines()[-1])


def test_robots_lists_every_preset_with_its_description():
    result = runner.invoke(app, ["robots", "--json"])
    assert result.exit_code == 0, result.output
    described = _last_json(result.output)
    assert set(described) == set(robot_presets()) >= {"b-free", "tracked-chair"}
    assert described["tracked-chair"]["seat"]["mechanism"] == "pitch"
    assert described["b-free"]["passenger"]["mass_kg"] == 22.0
    listing = result.output.strip().splitlines()[:-1]
    assert [line.split()[0] for line in listing] == list(described)  # one line per preset, then the JSON


@pytest.mark.parametrize("robot", ["no-such-robot", "missing.toml"])
def test_eval_refuses_a_bad_robot_naming_the_option(robot):
    result = runner.invoke(app, ["eval", "--robot", robot, "--episodes", "1"])
    assert result.exit_code != 0
    assert "--robot" in result.output and robot in result.output


def test_eval_runs_the_passenger_asked_for_and_reports_the_robot():
    result = runner.invoke(app, ["eval", "--policy", "scripted", "--robot", "tracked-chair", "--passenger-kg", "120",
                                 "--passenger-com-m", "0.36", "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    summary = _last_json(result.output)
    assert summary["robot"] == "tracked-chair" and summary["success_rate"] == 1.0
    assert summary["min_stability_margin_deg"] is not None


def test_a_learned_policy_refuses_another_robot_unless_told():
    refused = runner.invoke(app, ["eval", "--policy", "pretrained", "--robot", "tracked-chair", "--episodes", "1"])
    assert refused.exit_code != 0
    assert "trained on robot 'b-free'" in refused.output and "--allow-robot-mismatch" in refused.output
    allowed = runner.invoke(app, ["eval", "--policy", "pretrained", "--robot", "tracked-chair", "--episodes", "1",
                                  "--allow-robot-mismatch", "--json"])
    assert allowed.exit_code == 0, allowed.output
    assert _last_json(allowed.output)["robot"] == "tracked-chair"


def test_without_robot_a_learned_policy_runs_on_its_own_robot():
    _, needs = controller_factory("pretrained-passenger")
    assert needs["robot"] == "tracked-chair"
    _, needs = controller_factory("pretrained")
    assert "robot" not in needs  # trained before robots had names: the default robot
    with pytest.raises(ValueError, match="trained on robot 'tracked-chair'"):
        controller_factory("pretrained-passenger", robot="b-free")


def test_a_loaded_policy_names_its_own_robot_for_whoever_builds_its_env():
    # benchmarks build their env from load_controller(...).env_kwargs, which name the observation, not the
    # robot: own_robot_kwargs is what puts a policy trained with --robot on its own cameras
    assert own_robot_kwargs(load_controller("pretrained-passenger").policy) == {"robot": "tracked-chair"}
    assert own_robot_kwargs(load_controller("pretrained").policy) == {}


def test_train_refuses_a_bad_robot_before_anything_is_written(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["train", "--preset", "climb", "--robot", "nope", "--out", str(out)])
    assert result.exit_code != 0 and "nope" in result.output
    assert not out.exists()
