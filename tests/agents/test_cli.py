"""The train / plot / bench-update commands, mounted on a local typer app."""

from __future__ import annotations

import json

import pytest
import typer
from typer.testing import CliRunner

from flipper_rl.cli.train import register


@pytest.fixture
def cli():
    app, bench = typer.Typer(), typer.Typer()
    app.add_typer(bench, name="bench")
    register(app, bench)
    runner = CliRunner()
    return lambda *args: runner.invoke(app, [str(a) for a in args])


def test_train_resume_plot(cli, tmp_path):
    run = tmp_path / "pend"
    common = ["--set", "learning_starts=50", "--set", "eval_episodes=1", "--set", "hidden=16",
              "--set", "eval_every=200", "--no-progress"]
    res = cli("train", "--env", "Pendulum-v1", "--total-steps", 200, "--seed", 3, "--out", run,
              *common)
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["steps"] == 200
    config = json.loads((run / "config.json").read_text())
    assert config["loop"]["seed"] == 3 and config["agent"]["network"]["hidden"] == [16]
    res = cli("train", "--resume", run, "--total-steps", 400, "--no-progress")
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["steps"] == 400
    assert "resuming" in res.output
    res = cli("train", "--resume", run, "--total-steps", 400, "--no-progress")
    assert res.exit_code == 0 and "already complete" in res.output
    res = cli("plot", run, "--out", tmp_path / "fig.png")
    assert res.exit_code == 0 and (tmp_path / "fig.png").is_file()


def test_clear_errors(cli, tmp_path):
    res = cli("train", "--out", tmp_path / "x", "--set", "tau=abc")
    assert res.exit_code == 2 and "tau" in res.output and "'abc'" in res.output
    res = cli("train", "--out", tmp_path / "x", "--set", "bogus=1")
    assert res.exit_code == 2 and "bogus" in res.output
    res = cli("train", "--preset", "slow", "--out", tmp_path / "x")
    assert res.exit_code == 2 and "preset" in res.output
    res = cli("train")
    assert res.exit_code == 2 and "--out" in res.output
    res = cli("train", "--resume", tmp_path / "none")
    assert res.exit_code == 2 and "config.json" in res.output
    res = cli("train", "--out", tmp_path / "x", "--set", "updates_per_step=inf")
    assert res.exit_code == 2 and "updates_per_step" in res.output and "finite" in res.output
    res = cli("train", "--out", tmp_path / "x", "--algo", "nope")
    assert res.exit_code == 2 and "ddpg" in res.output
    res = cli("train", "--out", tmp_path / "x", "--env", "NoSuchEnv-v0", "--total-steps", 10)
    assert res.exit_code == 2 and "NoSuchEnv-v0" in res.output
    res = cli("train", "--resume", tmp_path / "x", "--preset", "paper")
    assert res.exit_code == 2 and "config.json says" in res.output
    res = cli("plot", tmp_path, "--out", tmp_path / "f.png")
    assert res.exit_code == 2 and "metrics.csv" in res.output


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_bench_update_json(cli, algo):
    res = cli("bench", "update", "--json", "--repeats", 2, "--block-updates", 2,
              "--buffer-size", 300, "--algo", algo)
    assert res.exit_code == 0, res.output
    result = json.loads(res.output.strip().splitlines()[-1])
    assert {"updates_per_s", "sb3_updates_per_s", "ratio", "replay_bytes_per_transition",
            "replay_mb_45000"} <= set(result)
    assert result["replay_mb_45000"] <= 128
    if algo != "ddpg":  # SB3's twin critics share one encoder: by default ours do too, on request not
        assert result["twin_shared_encoder"] is True
        res = cli("bench", "update", "--json", "--repeats", 1, "--block-updates", 1, "--buffer-size", 300,
                  "--algo", algo, "--no-shared-twin-encoder", "--no-sb3")
        separate = json.loads(res.output.strip().splitlines()[-1])
        assert separate["twin_shared_encoder"] is False
        assert separate["params_critic"] > result["params_critic"]


@pytest.mark.parametrize(("args", "expected"), [
    (["--env", "NoSuchEnv-v0", "--policy", "pretrained"], "NoSuchEnv-v0"),
    (["--env", "Pendulum-v1", "--policy", "pretrained"], "trained on"),
    (["--env", "Pendulum-v1", "--policy", "scripted"], "drives only"),
    (["--policy", "no/such/run"], "does not exist"),
])
def test_eval_refuses_envs_a_policy_cannot_act_in_with_one_line(args, expected):
    from flipper_rl.cli.app import app as main_app

    result = CliRunner().invoke(main_app, ["eval", "--episodes", "1", *args])
    assert result.exit_code == 2, result.output
    assert expected in result.output and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1
