"""The Ray sweep and its report: spec checking, a killed sweep restarted, the table."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flipper_rl.experiments.report import report
from flipper_rl.experiments.sweep import FINAL_EVAL
from flipper_rl.experiments.sweep_spec import load_sweep
from flipper_rl.training.logger import read_metrics

RUN = '{env_id = "Pendulum-v1", total_steps = 600, eval_every = 300, eval_episodes = 1, learning_starts = 100, '\
      'checkpoint_every = 150, hidden = [16, 16]}'


def _spec(tmp_path: Path, body: str = "") -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(body or f"""
[sweep]
seeds = [0, 1]
cpus_per_run = 1
threads_per_run = 1
eval_episodes = 2

[[runs]]
name = "ddpg"
preset = "fast"
set = {RUN}
""")
    return path


def test_the_spec_becomes_one_run_per_setting_seed_and_terrain(tmp_path):
    spec = _spec(tmp_path, """
[sweep]
seeds = [0, 3]
terrains = ["train", "heldout"]
[[runs]]
name = "a"
preset = "fast"
set = {total_steps = 100}
[[runs]]
name = "b"
algo = "td3"
""")
    sweep = load_sweep(spec, tmp_path / "out")
    names = [r.out.name for r in sweep.runs]
    # seed-major: a sweep stopped part way has every setting of its first seed
    assert names == [f"{n}_{t}_s{s}" for s in (0, 3) for t in ("train", "heldout") for n in "ab"]
    run = next(r for r in sweep.runs if r.out.name == "a_heldout_s3")
    cfg = run.config()
    assert cfg.loop.seed == 3 and cfg.env.env_kwargs["terrain"] == "heldout" and cfg.loop.total_steps == 100
    assert cfg.loop.torch_threads == 1
    assert {r.cpus for r in sweep.runs} == {1.0}


def test_a_run_may_reserve_its_own_cpus(tmp_path):
    spec = _spec(tmp_path, """
[sweep]
cpus_per_run = 0.5
[[runs]]
name = "one"
preset = "fast"
[[runs]]
name = "two-envs"
preset = "scratch"
cpus = 2
set = {num_envs = 2}
""")
    sweep = load_sweep(spec, tmp_path / "out")
    assert {r.out.name: r.cpus for r in sweep.runs} == {"one_s0": 0.5, "two-envs_s0": 2.0}


@pytest.mark.parametrize("body, message", [
    ("[sweep]\nseeds = []\n[[runs]]\nname = 'a'\npreset = 'fast'", "seeds"),
    ("[sweep]\ncpus = 2\n[[runs]]\nname = 'a'\npreset = 'fast'", "unknown key.*cpus"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\n[[runs]]\nname = 'a'\npreset = 'fast'", "name='a'"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\nset = {actor_lr = -1}", "actor_lr"),
    ("[[runs]]\nname = 'a'\npreset = 'nope'", "'a'.*nope"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\ncpus = 0", "'a'.*cpus=0"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\ncpus = 'two'", "cpus='two'"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\ncpus = true", "cpus=True"),
    ("[sweep]\ncpus_per_run = -1\n[[runs]]\nname = 'a'\npreset = 'fast'", "cpus_per_run=-1"),
    ("[sweep]\nthreads_per_run = 0\n[[runs]]\nname = 'a'\npreset = 'fast'", "threads_per_run"),
    ("[sweep]\nseeds = [0]", "no \\[\\[runs\\]\\]"),
    ("not toml [", "not valid TOML"),
])
def test_a_bad_spec_is_refused_by_name_before_any_run(tmp_path, body, message):
    with pytest.raises(ValueError, match=message):
        load_sweep(_spec(tmp_path, body), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def _sweep_cmd(spec: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "flipper_rl.cli.app", "sweep", str(spec), "--out", str(out), "--no-progress"]


def _kill_session(sid: int) -> None:
    """SIGKILL every process of session ``sid`` (the driver was started with ``start_new_session``)."""
    ps = subprocess.run(["ps", "-eo", "pid=,sid="], capture_output=True, text=True, check=True).stdout
    for line in ps.splitlines():
        pid, session = (int(x) for x in line.split())
        if session == sid and pid != os.getpid():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.mark.slow
def test_a_killed_sweep_restarted_finishes_every_run_once(tmp_path):
    spec, out = _spec(tmp_path), tmp_path / "sweep"
    env = {**os.environ, "RAY_AUTH_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(_sweep_cmd(spec, out), env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = [out / "ddpg_s0", out / "ddpg_s1"]
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:  # kill once some run has a checkpoint and not all are done
            if any((r / "last.pt").is_file() for r in runs) and not all((r / FINAL_EVAL).is_file() for r in runs):
                break
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.2)
        else:
            pytest.fail("no checkpoint within 600 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        # The killed driver's local Ray (GCS, raylet, workers in process groups of their own) must not
        # outlive it: kill its session, not every Ray on the machine (`ray stop --force` would also
        # kill a user's sweep running beside the tests).
        _kill_session(proc.pid)
    finished_before = {r.name: (r / FINAL_EVAL).stat().st_mtime_ns for r in runs if (r / FINAL_EVAL).is_file()}
    done = subprocess.run(_sweep_cmd(spec, out), env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    for r in runs:
        final = json.loads((r / FINAL_EVAL).read_text())
        assert final["steps"] == 600 and "Pendulum-v1" in final["eval"]
        steps, _ = read_metrics(r)["eval/return"]
        assert np.all(np.diff(steps) > 0), f"{r.name}: evaluation rows repeated or out of order: {steps}"
    for name, mtime in finished_before.items():  # a done run is not run again
        assert (out / name / FINAL_EVAL).stat().st_mtime_ns == mtime
        assert f"{name}: skipped (done)" in done.stdout
    table = report(out)
    assert "| ddpg | 2 / 2 |" in table
