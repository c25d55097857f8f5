"""Ctrl-C stops a run with envs in subprocesses (a terminal signals the whole process group).

A run started in the background by a shell without job control (``nohup ... &``, CI) ignores
SIGINT from the start: Python installs no KeyboardInterrupt handler then, so such a run is
stopped with SIGTERM (or SIGKILL) and resumed from its last checkpoint.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest


@pytest.mark.slow
def test_sigint_to_the_process_group_stops_a_vector_env_run(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "flipper_rl.cli.app", "train", "--env", "Pendulum-v1", "--total-steps", "100000",
           "--no-progress", "--set", "num_envs=2", "--set", "learning_starts=50", "--set", "hidden=16",
           "--set", "vector_dim=8", "--set", "buffer_size=1000", "--set", "eval_episodes=0",
           "--set", "log_every=50", "--out", str(out)]
    # SIGINT back to its default in the child: a shell without job control starts background jobs
    # (CI, nohup) with SIGINT ignored, and Python then installs no KeyboardInterrupt handler
    child = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while not (out / "metrics.csv").is_file() or (out / "metrics.csv").stat().st_size < 200:
            assert child.poll() is None, child.stdout.read().decode()
            assert time.monotonic() < deadline, "the run never started logging"
            time.sleep(0.5)
        os.killpg(child.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            pytest.fail("the run was still running 30 s after SIGINT")
    assert child.returncode != 0
    leftover = subprocess.run(["pgrep", "-g", str(child.pid)], capture_output=True, text=True).stdout.split()
    assert leftover == [], f"worker processes left behind: {leftover}"
