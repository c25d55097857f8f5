"""Every way of opening an export (the loader, the runtime, ``eval``, ``replay``) checks its contract against
its graph first, with a one-line error naming the file and the field: malformed files (issue 30, class A) and
a contract the graph does not match, or a graph that is not the one hashed in it (class B)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flipper_rl.deploy import ContractError, Runtime, load_contract

runner = CliRunner()


def _app():
    from flipper_rl.cli.app import app

    return app


def _depth(c):
    return [i for i in c["inputs"] if i["role"] == "depth"]


def _set(c, key, value):
    c[key] = value


def _frames(c, n, shape=True):
    for i in _depth(c):
        i["camera"]["frames"] = n
        if shape:
            i["shape"] = [-1, n, 34, 34]


def _width(c):
    for i in _depth(c):
        i["camera"]["width_px"], i["shape"] = 40, [-1, 4, 34, 40]


def _imu_shape(c):
    next(i for i in c["inputs"] if i["role"] == "imu")["shape"] = [-1, 7]


def _drop_proprio(c):
    c["inputs"] = [i for i in c["inputs"] if i["role"] != "proprio"]


def _extra_component(c):
    c["outputs"][1]["components"].append(dict(c["outputs"][1]["components"][0], name="extra"))


def _bad_hash(c):
    c["model_sha256"] = "0" * 64


CONTRACT_EDITS = {  # name: (edit of the contract dict, or raw bytes for contract.json; words the error must hold)
    "a JSON list": (b"[]", "JSON object"),
    "not UTF-8": (b'{"format": "\xff"}', "UTF-8"),
    "period text": (lambda c: _set(c, "control_period_s", "abc"), "control_period_s"),
    "period zero": (lambda c: _set(c, "control_period_s", 0), "control_period_s"),
    "period negative": (lambda c: _set(c, "control_period_s", -0.25), "control_period_s"),
    "no robot": (lambda c: c.pop("robot"), "robot"),
    "no inputs": (lambda c: _set(c, "inputs", []), "inputs"),
    "six frames": (lambda c: _frames(c, 6), "shape"),
    "frames beside shape": (lambda c: _frames(c, 6, shape=False), "frames"),
    "depth width": (_width, "shape"),
    "imu shape": (_imu_shape, "shape"),
    "an input missing": (_drop_proprio, "proprio"),
    "a command too many": (_extra_component, "components"),
    "another hash": (_bad_hash, "sha256"),
}
GRAPH_EDITS = {  # name: new bytes of policy.onnx from the old (in an export made before graphs were hashed)
    "truncated graph": lambda b: b[:1000],
    "empty graph": lambda b: b"",
    "random graph": lambda b: os.urandom(50_000),
}
HASHED = "truncated graph, hashed"
"""A truncated graph in an export with its graph's sha256: refused by the hash."""


@pytest.fixture(scope="module")
def good(exported_small):
    return exported_small["actor-2d"][1]


def _broken(good: Path, tmp_path: Path, case: str) -> tuple[Path, str, str]:
    """A copy of ``good`` with one case's damage: (directory, the damaged file's name, words the error holds)."""
    bad = tmp_path / case.replace(" ", "_")
    shutil.copytree(good, bad)
    if case in GRAPH_EDITS or case == HASHED:
        graph = bad / "policy.onnx"
        graph.write_bytes(graph.read_bytes()[:1000] if case == HASHED else GRAPH_EDITS[case](graph.read_bytes()))
        if case != HASHED:
            contract = json.loads((bad / "contract.json").read_text())
            del contract["model_sha256"]
            (bad / "contract.json").write_text(json.dumps(contract))
        return bad, "policy.onnx", "sha256" if case == HASHED else "ONNX"
    edit, words = CONTRACT_EDITS[case]
    if isinstance(edit, bytes):
        (bad / "contract.json").write_bytes(edit)
    else:
        contract = json.loads((bad / "contract.json").read_text())
        edit(contract)
        (bad / "contract.json").write_text(json.dumps(contract))
    return bad, "policy.onnx" if case == "another hash" else "contract.json", words


CASES = [*CONTRACT_EDITS, *GRAPH_EDITS, HASHED]


@pytest.mark.parametrize("case", CASES)
def test_a_bad_export_is_refused_by_the_loader_and_the_runtime_naming_file_and_field(good, tmp_path, case):
    bad, name, words = _broken(good, tmp_path, case)
    for opener in (load_contract, Runtime):
        with pytest.raises(ContractError) as info:
            opener(bad)
        message = str(info.value)
        assert "\n" not in message and str(bad / name) in message and words in message, message


@pytest.mark.parametrize("case", CASES)
def test_eval_of_a_bad_export_is_a_one_line_error(good, tmp_path, case):
    bad, name, words = _broken(good, tmp_path, case)
    result = runner.invoke(_app(), ["eval", "--policy", str(bad), "--episodes", "1"])
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith("error:") and name in lines[0] and words in lines[0], result.output


def test_a_graph_beside_another_contract_is_refused_by_its_hash(exported_small, tmp_path):
    """What a re-export killed between two files would leave: the other kind's graph, this contract."""
    mixed = tmp_path / "mixed"
    shutil.copytree(exported_small["actor-2d"][1], mixed)
    shutil.copy(exported_small["actor-3d"][1] / "policy.onnx", mixed / "policy.onnx")
    with pytest.raises(ContractError, match=r"policy\.onnx.*sha256"):
        load_contract(mixed)


def test_an_export_stores_its_graph_hash_and_one_made_before_hashes_still_loads(good, tmp_path):
    contract = json.loads((good / "contract.json").read_text())
    assert contract["model_sha256"] == hashlib.sha256((good / "policy.onnx").read_bytes()).hexdigest()
    old = tmp_path / "old"
    shutil.copytree(good, old)
    del contract["model_sha256"]
    (old / "contract.json").write_text(json.dumps(contract))
    assert load_contract(old).kind == "actor"


@pytest.fixture(scope="module")
def bag(good, tmp_path_factory):
    from flipper_rl.integrations.ros2 import record_episode

    out = tmp_path_factory.mktemp("bag") / "bag"
    record_episode(good, out, camera=None, env_kwargs={"max_episode_steps": 3})
    return out


def test_replay_of_a_zero_period_is_refused_not_a_hang(good, bag, tmp_path):
    bad = tmp_path / "zero"
    shutil.copytree(good, bad)
    contract = json.loads((bad / "contract.json").read_text())
    contract["control_period_s"] = 0
    (bad / "contract.json").write_text(json.dumps(contract))
    done = subprocess.run([sys.executable, "-m", "flipper_rl.cli", "replay", "--bag", str(bag), "--model", str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "control_period_s" in done.stderr, done.stderr
