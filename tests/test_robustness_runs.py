"""Where a robustness matrix may write, what it may run, and its chunks on Ray.

The matrix's own results are :mod:`tests.test_robustness`; here: ``--out`` refuses a run's or a
sweep's directory (the run-directory rule ``train`` uses), an exported policy directory is a
controller, a failed Ray task leaves the others running, and a driver killed with SIGKILL leaves
no worker behind writing chunks.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_reliability_sweeps import _end_driver, _left_after_kill, _processes
from typer.testing import CliRunner

from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.deployed import NATIVE_SUFFIX, deployed_factory
from flipper_rl.control.evaluation import evaluate
from flipper_rl.experiments.ray_tasks import TaskFailure, run_tasks
from flipper_rl.experiments.robustness import Cell, run_matrix
from flipper_rl.sim.sensors import RobotCameraSpec
from flipper_rl.storage import CONFIG, SB3_CONFIG

CELL = Cell("std", "standard", {"max_episode_steps": 20}, "standard, 20 steps")


def _cli(*argv: str):
    import typer

    from flipper_rl.cli.robustness import register

    app = typer.Typer()

    @app.callback()
    def main() -> None:
        pass

    register(app)
    return CliRunner().invoke(app, ["robustness", *argv])


@pytest.mark.parametrize("held", ["train", "sb3", "sweep"])
def test_out_refuses_a_run_or_a_sweep_directory_in_one_line(tmp_path, held):
    out = tmp_path / "out"
    where = out / "ddpg_s0" if held == "sweep" else out
    where.mkdir(parents=True)
    (where / (SB3_CONFIG if held == "sb3" else CONFIG)).write_text("{}")
    before = sorted(out.rglob("*"))
    result = _cli("--out", str(out), "--controllers", "scripted", "--episodes", "1", "--workers", "1",
                  "--no-progress")
    assert result.exit_code == 2, result.output
    error = [line for line in result.output.splitlines() if "error:" in line]
    assert len(error) == 1 and "--out" in error[0] and str(out) in error[0], result.output
    assert ("ddpg_s0/" if held == "sweep" else (SB3_CONFIG if held == "sb3" else CONFIG)) in error[0]
    assert sorted(out.rglob("*")) == before  # nothing written there
    with pytest.raises(ValueError, match="out_dir: .*pick a new directory"):
        run_matrix([CELL], ["scripted"], 1, 0, out, workers=1, progress=False)


def test_a_folder_of_matrix_files_is_not_a_run_directory(tmp_path):
    """A matrix's own output (spec.json, chunks/, matrix.*) resumes: it is not refused as a run."""
    first = run_matrix([CELL], ["scripted"], 2, 0, tmp_path, workers=1, chunk=1, progress=False)
    assert run_matrix([CELL], ["scripted"], 2, 0, tmp_path, workers=1, chunk=1, progress=False) == first


def test_an_exported_policy_directory_is_a_controller(tmp_path, exported_small):
    model = str(exported_small["actor-2d"][1])
    report = run_matrix([CELL], [model], 2, 3, tmp_path / "out", workers=1, progress=False)
    factory, needs = deployed_factory(model)
    summary, results = evaluate(factory, 2, 3, {"terrain": CELL.terrain, **needs, **CELL.env_kwargs},
                                progress=False, env_id=CELL.env_id)
    [chunk] = (tmp_path / "out" / "chunks").glob("*/std/3.json")  # the folder: the path, made folder-safe
    rows = json.loads(chunk.read_text())["results"]
    assert rows == json.loads(json.dumps([dataclasses.asdict(r) for r in results]))
    assert {k: report["results"][0][k] for k in summary} == summary
    result = _cli("--matrix", str(_cells_file(tmp_path)), "--controllers", model, "--episodes", "1",
                  "--workers", "1", "--out", str(tmp_path / "cli"), "--no-progress")
    assert result.exit_code == 0, result.output
    chair = Cell("chair", "standard", {"robot": "tracked-chair", "max_episode_steps": 5})
    with pytest.raises(ValueError, match="exported for robot 'b-free', not 'tracked-chair'.*--allow-robot-mismatch"):
        run_matrix([chair], [model], 1, 0, tmp_path / "chair", workers=1, progress=False)
    report = run_matrix([chair], [model], 1, 0, tmp_path / "chair", workers=1, progress=False,
                        allow_robot_mismatch=True)
    assert report["results"][0]["episodes"] == 1


def test_an_exported_model_with_native_runs_on_the_robots_own_images_and_only_an_exported_one(tmp_path, exported_small):
    model = str(exported_small["actor-2d"][1])
    factory, _ = controller_factory(model + NATIVE_SUFFIX)
    controller = factory(0)
    assert controller.bridge.camera == RobotCameraSpec()  # 424 x 240 uint16 mm, ray cast at the mounts
    assert controller_factory(model)[0](0).bridge.camera is None  # parity mode: the policy's own grid
    short = Cell("std", "standard", {"max_episode_steps": 3}, "standard, 3 steps")
    report = run_matrix([short], [model + NATIVE_SUFFIX], 1, 0, tmp_path / "out", workers=1, progress=False)
    assert report["results"][0]["episodes"] == 1 and report["results"][0]["controller"] == model + NATIVE_SUFFIX
    with pytest.raises(ValueError, match=r"'pretrained\+native': \+native runs an exported model"):
        controller_factory("pretrained" + NATIVE_SUFFIX)


def test_an_unknown_controller_lists_exported_directories_as_allowed(tmp_path):
    result = _cli("--matrix", str(_cells_file(tmp_path)), "--controllers", str(tmp_path / "nope"),
                  "--episodes", "1", "--workers", "1", "--out", str(tmp_path / "o"))
    assert result.exit_code == 2 and "exported policy directory" in result.output, result.output


def _cells_file(tmp_path: Path, steps: int = 20) -> Path:
    path = tmp_path / "cells.json"
    path.write_text(json.dumps([{"name": "std", "terrain": "standard", "env_kwargs": {"max_episode_steps": steps}}]))
    return path


def test_a_failed_ray_task_leaves_the_others_running():
    # a module-level function the workers import by name (Ray takes no builtins)
    outcomes = run_tasks(json.loads, ["2", "not json", "3"], names=["a", "b", "c"], desc="test", unit="task",
                         local_cpus=1, max_in_flight=1, progress=False)
    assert outcomes[0] == 2 and outcomes[2] == 3
    assert isinstance(outcomes[1], TaskFailure) and isinstance(outcomes[1].error, ValueError)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the watchdog is Linux's")
def test_a_matrix_driver_killed_with_sigkill_leaves_no_worker_and_writes_no_chunk(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "flipper_rl.cli.app", "robustness", "--matrix", str(_cells_file(tmp_path, 150)),
           "--controllers", "scripted", "--episodes", "2000", "--chunk", "1", "--workers", "2", "--out", str(out),
           "--no-progress"]
    env = {**os.environ, "RAY_AUTH_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    watchdogs: list[int] = []
    try:
        deadline = time.monotonic() + 300
        while len(list(out.glob("chunks/*/*/*.json"))) < 2:  # Ray is up and both workers write chunks
            assert proc.poll() is None, "the matrix ended before it could be killed"
            assert time.monotonic() < deadline, "no chunks within 300 s"
            time.sleep(0.2)
        watchdogs = [pid for pid, (sid, ppid, _) in _processes().items() if ppid == proc.pid and sid != proc.pid]
        assert watchdogs, "no watchdog beside the driver"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        at_kill = {p.name for p in out.glob("chunks/*/*/*.json")}
        left = _left_after_kill(proc, watchdogs)
        assert not left, f"still running 15 s after the driver was killed: {left}"
        time.sleep(2)  # a worker that survived unseen would write its next chunk within this (episodes ~0.3 s)
        after = {p.name for p in out.glob("chunks/*/*/*.json")}
        assert after == at_kill, f"chunks written after the kill: {sorted(after - at_kill)}"
    finally:
        _end_driver(proc, watchdogs)
