"""Run directories and the files of every writer: a directory holding a run is refused, a refused
request writes nothing, an OS failure of a writer is one line naming the path, and rendering works
on a headless machine without MUJOCO_GL."""

from __future__ import annotations

import errno
import io
import json
import os
import shutil
import subprocess
import sys

import pytest
import torch
from typer.testing import CliRunner

from flipper_rl.cli.app import app
from flipper_rl.storage import load_checkpoint, save_checkpoint

PENDULUM = ["--env", "Pendulum-v1", "--set", "learning_starts=50", "--set", "eval_episodes=1", "--set", "hidden=16",
            "--set", "vector_dim=8", "--set", "eval_every=100", "--set", "checkpoint_every=100",
            "--set", "log_every=50", "--set", "buffer_size=500", "--no-progress"]
"""A run of a few seconds."""


def _cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _one_line_error(result, *fragments: str) -> None:
    """A refusal: exit status 2, one ``error:`` line holding every fragment, no traceback."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    errors = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in result.output, result.output
    for fragment in fragments:
        assert fragment in errors[0], (fragment, errors[0])


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    """A finished 200-step Pendulum run (metrics with evaluations, last.pt)."""
    run = tmp_path_factory.mktemp("runs") / "pend_s0"
    result = _cli("train", "--out", run, "--total-steps", 200, *PENDULUM)
    assert result.exit_code == 0, result.output
    return run


def _no_temporary_files(folder) -> list[str]:
    return [str(p) for p in folder.rglob("*") if ".tmp" in p.name]


# --- a directory that holds a run is refused ----------------------------------------------------
def test_new_run_into_a_directory_holding_another_run_is_refused(tmp_path):
    old_log = tmp_path / "old_log"
    old_log.mkdir()
    (old_log / "metrics.csv").write_text("step,key,value,wall_time\n5,train/x,1.0,0\n")
    before = (old_log / "metrics.csv").read_bytes()
    _one_line_error(_cli("train", "--out", old_log, "--total-steps", 100, *PENDULUM), str(old_log), "metrics.csv")
    assert (old_log / "metrics.csv").read_bytes() == before  # nothing appended to the old log
    assert sorted(p.name for p in old_log.iterdir()) == ["metrics.csv"]

    sb3 = tmp_path / "sb3_s0"  # a finished SB3 sweep run
    sb3.mkdir()
    (sb3 / "sb3_config.json").write_text(json.dumps({"kind": "sb3", "algo": "SAC"}))
    (sb3 / "model.zip").write_bytes(b"PK\x05\x06" + b"\0" * 18)
    _one_line_error(_cli("train", "--out", sb3, "--total-steps", 100, *PENDULUM), str(sb3), "sb3_config.json",
                    "model.zip")
    assert sorted(p.name for p in sb3.iterdir()) == ["model.zip", "sb3_config.json"]  # no DDPG checkpoint beside it


def test_a_run_holds_its_directory_and_one_without_checkpoint_restarts_corrected(tmp_path, pendulum_run):
    from flipper_rl.integrations.sb3.baseline import SB3Config, train_sb3
    from flipper_rl.storage import RunDirError
    from flipper_rl.training.rundir import RunDirLock

    run = tmp_path / "run"
    shutil.copytree(pendulum_run, run)
    with RunDirLock(run) as live:  # another process training it
        live.acquire()
        _one_line_error(_cli("train", "--resume", run, "--total-steps", 300, "--no-progress"), str(run),
                        "another process")
    with pytest.raises(RunDirError, match="config.json"):  # an SB3 baseline does not write into it either
        train_sb3(SB3Config(algo="SAC", env_id="Pendulum-v1", env_kwargs={}, eval_env_kwargs={}), run)
    # a try that died before its first checkpoint, with a config to correct
    (run / "last.pt").unlink()
    (run / "best.pt").unlink()
    shutil.rmtree(run / "evals")
    result = _cli("train", "--resume", run, "--total-steps", 100, "--set", "eval_every=50", "--no-progress")
    assert result.exit_code == 0 and "no checkpoint yet" in result.output, result.output
    assert json.loads((run / "config.json").read_text())["loop"]["eval_every"] == 50


# --- a refused request writes nothing --------------------------------------------------------------
def test_refused_train_leaves_nothing_and_the_corrected_command_runs(tmp_path):
    run = tmp_path / "run"
    _one_line_error(_cli("train", "--out", run, "--env", "NoSuchEnv-v0", "--total-steps", 10), "NoSuchEnv-v0")
    assert not run.exists() or not any(run.iterdir())
    # the flipper env takes the bad evaluation terrain only when the evaluation env is made
    _one_line_error(_cli("train", "--out", run, "--total-steps", 2, "--set", "eval_episodes=1",
                         "--set", 'eval_env_kwargs={"terrain": "bogus"}', "--no-progress"), "bogus")
    assert not run.exists() or not any(run.iterdir()), sorted(p.name for p in run.iterdir())
    result = _cli("train", "--out", run, "--total-steps", 100, *PENDULUM)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output.strip().splitlines()[-1])["steps"] == 100


# --- outputs that cannot be written ------------------------------------------------------------------
def test_report_and_plot_to_an_unwritable_place_are_one_line_errors(tmp_path, pendulum_run):
    sweep = pendulum_run.parent
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    _one_line_error(_cli("report", sweep, "--out", blocker / "table.md"), str(blocker / "table.md"), "not a folder")
    _one_line_error(_cli("report", sweep, "--figure", blocker / "curves.png"), str(blocker / "curves.png"))
    _one_line_error(_cli("plot", pendulum_run, "--out", blocker / "plot.png"), str(blocker / "plot.png"))
    _one_line_error(_cli("curves", pendulum_run, "--metric", "eval/return", "--out", blocker / "c.png"),
                    str(blocker / "c.png"))
    assert blocker.read_text() == "not a folder" and not _no_temporary_files(tmp_path)


def _disk_full_after(limit: int):
    """A ``torch.save`` whose writes of ``last.pt`` fail as on a full disk once ``limit`` bytes are in."""
    real_save = torch.save

    class FullDisk(io.RawIOBase):
        def __init__(self, target) -> None:
            self.target, self.written = target, 0

        def writable(self) -> bool:
            return True

        def write(self, data) -> int:
            if self.written + len(data) > limit:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            self.written += len(data)
            return self.target.write(data)

    def save(obj, f, *args, **kwargs):
        if str(getattr(f, "name", "")).endswith("last.pt.tmp"):
            f = FullDisk(f)
        return real_save(obj, f, *args, **kwargs)

    return save


def test_full_disk_while_saving_a_checkpoint(tmp_path, pendulum_run, monkeypatch):
    run = tmp_path / "run"
    shutil.copytree(pendulum_run, run)
    before = (run / "last.pt").read_bytes()
    monkeypatch.setattr(torch, "save", _disk_full_after(1000))
    _one_line_error(_cli("train", "--resume", run, "--total-steps", 300, "--no-progress"), str(run / "last.pt"),
                    "No space left on device")
    assert (run / "last.pt").read_bytes() == before and load_checkpoint(run / "last.pt")["kind"] == "last"
    assert not _no_temporary_files(run)
    with pytest.raises(OSError, match="No space left on device") as exc:  # the library's error, for any caller
        save_checkpoint(run / "last.pt", {"policy": {"w": torch.zeros(1000)}})
    assert str(run / "last.pt") in str(exc.value) and "enforce fail" not in str(exc.value)
    assert not _no_temporary_files(run)


# --- rendering on a headless machine ----------------------------------------------------------------
def test_rendering_headless_without_mujoco_gl(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    check = ("import gymnasium as gym, flipper_rl\n"
             "from gymnasium.utils.env_checker import check_env\n"
             "env = gym.make(flipper_rl.ENV_ID, render_mode='rgb_array')\n"
             "check_env(env.unwrapped)\n"
             "env.reset(seed=0)\n"
             "assert env.render().ndim == 3\n")
    done = subprocess.run([sys.executable, "-c", check], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    video = tmp_path / "v.gif"
    done = subprocess.run([sys.executable, "-m", "flipper_rl.cli", "video", "--policy", "scripted", "--out", video,
                           "--width", "64", "--height", "48", "--speedup", "64", "--num-steps", "1"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and video.stat().st_size > 0, done.stderr[-2000:]
    assert "DISPLAY" not in done.stderr and "FatalError" not in done.stderr
