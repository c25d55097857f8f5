"""An export is one atomic unit that refuses what it must not replace, and ``record``/``replay``/``export``
refuse an ``--out`` they cannot write, naming ``--out``, with nothing written (issue 30, class C)."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flipper_rl.deploy import load_contract

runner = CliRunner()


def _app():
    from flipper_rl.cli.app import app

    return app


@pytest.fixture(scope="module")
def good(exported_small):
    return exported_small["actor-2d"][1]


@pytest.fixture(scope="module")
def bag(good, tmp_path_factory):
    from flipper_rl.integrations.ros2 import record_episode

    out = tmp_path_factory.mktemp("bag") / "bag"
    record_episode(good, out, camera=None, env_kwargs={"max_episode_steps": 3})
    return out


def _outs(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "a_file").write_text("x")
    return {"under a file": str(tmp_path / "a_file" / "out"), "in /proc": "/proc/flipper_rl_out", "empty": ""}


def _refused_naming_out(result, out: str, cwd: Path) -> None:
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2 and len(lines) == 1, result.output
    assert lines[0].startswith(f"error: --out {out!r}"), result.output
    assert not any(cwd.iterdir()) and not (out and Path(out).exists())


@pytest.mark.parametrize("where", ["under a file", "in /proc", "empty"])
@pytest.mark.parametrize("command", ["record", "replay", "export"])
def test_an_out_that_cannot_be_written_is_one_error_naming_out(good, bag, tmp_path, monkeypatch, command, where):
    out = _outs(tmp_path)[where]
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    args = {"record": ["record", "--model", str(good), "--policy-grid", "--max-steps", "2"],
            "replay": ["replay", "--bag", str(bag), "--model", str(good)],
            "export": ["export", "--policy", str(good.parent / "policy.pt")]}[command]
    _refused_naming_out(runner.invoke(_app(), [*args, "--out", out]), out, cwd)


def _tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def _export(policy: str, out: Path, *more: str):
    return runner.invoke(_app(), ["export", "--policy", policy, "--out", str(out), *more])


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "moved aside"])
def test_export_refuses_an_existing_export_unless_forced_then_replaces_it_whole(exported_small, tmp_path,
                                                                                monkeypatch, exchange):
    if not exchange:  # an OS or file system without renameat2's exchange
        monkeypatch.setattr("flipper_rl.export.unit._exchange", lambda a, b: False)
    out = tmp_path / "model"
    shutil.copytree(exported_small["actor-2d"][1], out)
    before = _tree(out)
    q_checkpoint = str(exported_small["q"][1].parent / "policy.pt")
    result = _export(q_checkpoint, out)
    assert result.exit_code == 2 and "--force" in result.output and f"--out {str(out)!r}" in result.output
    assert _tree(out) == before
    result = _export(q_checkpoint, out, "--force")
    assert result.exit_code == 0, result.output
    assert load_contract(out).kind == "q" and sorted(p.name for p in tmp_path.iterdir()) == ["model"]


RUN_LIKE = {  # a folder export must not write into: files to create
    "a training run": {"config.json": "{}", "metrics.csv": "step\n"},
    "an SB3 run": {"sb3_config.json": "{}"},
    "a sweep": {"td3_s0/config.json": "{}", "td3_s0/final_eval.json": "{}"},
    "a robustness matrix": {"spec.json": "{}", "chunks/x.json": "{}"},
    "other files": {"notes.txt": "mine"},
}


@pytest.mark.parametrize("kind", list(RUN_LIKE))
@pytest.mark.parametrize("force", [False, True])
def test_export_refuses_a_folder_that_is_not_an_export(exported_small, tmp_path, kind, force):
    out = tmp_path / "folder"
    for name, text in RUN_LIKE[kind].items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)
    before = _tree(out)
    result = _export(str(exported_small["actor-2d"][1].parent / "policy.pt"), out, *(["--force"] if force else []))
    assert result.exit_code == 2 and f"error: --out {str(out)!r}" in result.output, result.output
    assert _tree(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["folder"]


@pytest.mark.parametrize("policy", ["scripted", "flat", "paper-posture", "random"])
def test_export_of_a_reference_controller_says_it_has_nothing_to_export(tmp_path, policy):
    result = _export(policy, tmp_path / "out")
    assert result.exit_code == 2 and "reference controller" in result.output and "nothing to export" in result.output
    assert not (tmp_path / "out").exists()


def _no_graph(*args):
    raise ValueError("this policy kind has no ONNX graph")


REFUSALS = {  # how an export fails: (policy, the function replaced, by what, words of the error)
    "an unknown policy": ("pretrained-nonesuch", None, None, "no shipped policy"),
    "a policy without a graph": ("actor-2d", "flipper_rl.export.graph.graph_io", _no_graph, "no ONNX graph"),
    "a failed parity check": ("actor-2d", "flipper_rl.export.parity.compare", lambda *a: 1.0, "differ by 1"),
}


@pytest.mark.parametrize("case", list(REFUSALS))
def test_a_refused_export_leaves_nothing(exported_small, tmp_path, monkeypatch, case):
    policy, target, replacement, words = REFUSALS[case]
    if policy in exported_small:
        policy = str(exported_small[policy][1].parent / "policy.pt")
    if target is not None:
        monkeypatch.setattr(target, replacement)
    out = tmp_path / "deep" / "out"
    result = _export(policy, out)
    assert result.exit_code == 2 and f"error: --policy {policy!r}" in result.output and words in result.output, \
        result.output
    assert list(tmp_path.iterdir()) == []


KILLED = """
import sys, time
from pathlib import Path
import flipper_rl.export.parity as parity

def stall(policy, model, inputs):
    Path(sys.argv[3]).write_text(str(Path(model).stat().st_size))  # the new graph is on disk
    time.sleep(600)

parity.compare = stall
from flipper_rl.export import export_policy_dir
export_policy_dir(sys.argv[1], sys.argv[2], force=True)
"""


def test_a_reexport_killed_midway_leaves_the_old_export_whole(exported_small, tmp_path):
    out = tmp_path / "model"
    shutil.copytree(exported_small["actor-2d"][1], out)
    before = _tree(out)
    mark = tmp_path / "graph-written"
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(exported_small["q"][1].parent / "policy.pt"), str(out),
                             str(mark)])
    try:
        deadline = time.monotonic() + 120
        while not mark.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert mark.exists(), "the export never reached its parity check"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert _tree(out) == before and load_contract(out).kind == "actor"


def test_bags_go_through_the_writing_path_without_torch(good, bag, tmp_path):
    out = tmp_path / "replayed"
    code = ("import sys\nsys.modules['torch'] = None\nfrom flipper_rl.integrations.ros2 import replay\n"
            f"print(len(replay({str(bag)!r}, {str(good)!r}, {str(out)!r})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and int(done.stdout.split()[-1]) > 0, done.stderr
    assert (out / "metadata.yaml").is_file()
