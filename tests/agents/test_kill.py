"""Runs killed with SIGKILL (a real subprocess, no cleanup) resume to the same end.

Each child runs ``flipper-rl train`` on Pendulum-v1 with one hook that kills its own
process at a chosen moment: before the first checkpoint, right after one, or halfway
through writing one. The parent then resumes with ``--resume DIR`` alone and checks
that the run ends at its step budget with a loadable policy.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap

import pytest
from typer.testing import CliRunner

from flipper_rl.agents.policies.actor import load_policy
from flipper_rl.cli.app import app
from flipper_rl.training.logger import read_metrics

TOTAL = 400
ARGS = ["train", "--env", "Pendulum-v1", "--total-steps", str(TOTAL), "--no-progress",
        "--set", "learning_starts=50", "--set", "hidden=16", "--set", "vector_dim=8", "--set", "buffer_size=1000",
        "--set", "eval_every=200", "--set", "eval_episodes=1", "--set", "checkpoint_every=200",
        "--set", "checkpoint_every_s=3600", "--set", "log_every=50"]

HOOKS = {
    # 150 steps in, no checkpoint yet (the first is due at step 200)
    "before_first_checkpoint": """
        from flipper_rl.agents.algorithms.ddpg import DDPG
        observe = DDPG.observe
        def hook(self, t):
            observe(self, t)
            if self.steps == 150:
                os.kill(os.getpid(), signal.SIGKILL)
        DDPG.observe = hook
    """,
    # the moment the step-200 last.pt is complete
    "right_after_a_checkpoint": """
        import flipper_rl.training.run as run
        save = run.save_checkpoint
        def hook(path, payload):
            save(path, payload)
            if path.name == "last.pt":
                os.kill(os.getpid(), signal.SIGKILL)
        run.save_checkpoint = hook
    """,
    # halfway through writing the second last.pt (step 400): the step-200 one must survive
    "during_a_checkpoint_write": """
        import flipper_rl.storage as storage
        atomic = storage.atomic_write_bytes
        count = {"last": 0}
        def hook(path, write):
            if path.name != "last.pt":
                return atomic(path, write)
            count["last"] += 1
            if count["last"] < 2:
                return atomic(path, write)
            def torn(f):
                import io
                buf = io.BytesIO()
                write(buf)
                f.write(buf.getvalue()[: len(buf.getvalue()) // 2])
                f.flush()
                os.kill(os.getpid(), signal.SIGKILL)
            return atomic(path, torn)
        storage.atomic_write_bytes = hook
    """,
}


def _child(hook: str, run_dir) -> subprocess.CompletedProcess:
    script = "import os, signal, sys\n" + textwrap.dedent(hook) + textwrap.dedent(f"""
        from flipper_rl.cli.app import app
        app({json.dumps([*ARGS, "--out", str(run_dir)])}, prog_name="flipper-rl")
    """)
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("moment", list(HOOKS))
def test_sigkilled_run_resumes_to_its_end(tmp_path, moment):
    run_dir = tmp_path / "run"
    child = _child(HOOKS[moment], run_dir)
    assert child.returncode == -signal.SIGKILL, child.stderr
    assert (run_dir / "config.json").is_file()
    assert (run_dir / "last.pt").is_file() == (moment != "before_first_checkpoint")
    result = CliRunner().invoke(app, ["train", "--resume", str(run_dir), "--no-progress"])
    assert result.exit_code == 0, result.output
    expected_note = "no checkpoint yet" if moment == "before_first_checkpoint" else "resuming"
    assert expected_note in result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["steps"] == TOTAL
    policy = load_policy(run_dir)
    assert policy([1.0, 0.0, 0.0]).shape == (1,)
    steps = read_metrics(run_dir)["train/episode_return"][0]
    assert list(steps) == [200, 400]  # one row per episode: none lost, none duplicated
