"""Opening an exported model directory: ``contract.json`` checked against ``policy.onnx``, before anything runs.

:func:`load_contract` is the one way in (``eval``, ``record``, ``replay``, :class:`~flipper_rl.deploy.Runtime`
all open an export through it). It refuses, with one line naming the file and the field, a contract that is
not UTF-8 JSON holding an object, of another format, missing a field the runtime uses or holding one of the
wrong type or out of range (:mod:`flipper_rl.deploy.contract_fields`), a graph that ONNX Runtime cannot load,
a graph whose sha256 is not the contract's ``model_sha256`` (checked when the contract has one: exports made
before it was written still load), and a contract whose inputs and outputs (names, shapes, types) are not the
graph's own. The fields are documented where they are written (:mod:`flipper_rl.export.contract`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flipper_rl.deploy.contract_fields import FORMAT, KINDS, ContractError, Fields, check_fields

__all__ = ["FORMAT", "KINDS", "Contract", "ContractError", "load_contract"]


@dataclass(frozen=True)
class Contract:
    """The parts of ``contract.json`` the runtime uses (``raw`` holds all of it).

    Attributes:
        directory: The model directory.
        kind: ``"actor"``, ``"q"`` or ``"recurrent"``.
        control_period_s: Time between two control steps (s).
        inputs: The graph's inputs in order, each a dict with ``name``, ``shape``, ``role``.
        command_names: Name of each command component (radians or m/s, as the contract says).
        raw: The whole contract.
    """

    directory: Path
    kind: str
    control_period_s: float
    inputs: tuple[dict[str, Any], ...]
    command_names: tuple[str, ...]
    raw: dict[str, Any]

    @property
    def model_path(self) -> Path:
        """The graph's file."""
        return self.directory / self.raw["model"]

    def input(self, role: str) -> list[dict[str, Any]]:
        """The inputs of one role (``depth``, ``imu``, ``proprio``)."""
        return [i for i in self.inputs if i.get("role") == role]


def _read(path: Path) -> dict[str, Any]:
    """``contract.json`` as a dict, or a one-line error saying why not."""
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ContractError(f"{path}: unreadable ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ContractError(f"{path}: not UTF-8 text (byte {exc.start}); allowed: the UTF-8 JSON export "
                            "writes") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ContractError(f"{path}: not JSON ({exc})") from None
    if not isinstance(raw, dict):
        raise ContractError(f"{path}: holds a JSON {type(raw).__name__}; allowed: a JSON object (the contract's "
                            "fields)")
    return raw


def _session(model_path: Path, blob: bytes):
    """An ONNX Runtime session of the graph's bytes (the CPU provider, one thread), or a one-line error."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(blob, options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # ONNX Runtime raises its own types (InvalidProtobuf, Fail, InvalidGraph, ...)
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise ContractError(f"{model_path}: not an ONNX graph ONNX Runtime can load ({reason})") from None


def _dims(shape) -> list:
    return [d if isinstance(d, int) else "batch" if d is None else str(d) for d in shape]


def _fits(contract_shape: list[int], graph_shape: list) -> bool:
    """The contract's shape (-1: any size) against the graph's (a name or None: a dynamic axis)."""
    return len(contract_shape) == len(graph_shape) and all(
        c == -1 or not isinstance(g, int) or g < 0 or c == g for c, g in zip(contract_shape, graph_shape, strict=True))


def _match(f: Fields, model: str, what: str, expected: dict[str, tuple[str, list[int], str]], graph) -> None:
    """The graph's inputs or outputs (``what``) against the contract's: every name, shape and type.

    Args:
        expected: name -> (the contract's field, its shape, the ONNX type it means).
    """
    found = {node.name: node for node in graph}
    for name in found:
        if name not in expected:
            f.fail(what, f"lacks the graph's {what[:-1]} {name!r} ({model} has {', '.join(found)})")
    for name, (field, shape, onnx_type) in expected.items():
        node = found.get(name)
        if node is None:
            f.fail(field, f"names {what[:-1]} {name!r}, which {model} does not have; it has {', '.join(found)}")
        if not _fits(shape, list(node.shape)):
            f.fail(f"{field}.shape", f"{shape} does not match {model}'s {what[:-1]} {name!r} of shape "
                                     f"{_dims(node.shape)}")
        if node.type != onnx_type:
            f.fail(field, f"says {name!r} is {onnx_type}; in {model} it is {node.type}")


def _graph_io(raw: dict[str, Any], inputs, outputs) -> tuple[dict, dict]:
    """What the contract says the graph takes and gives: name -> (field, shape, ONNX type)."""
    floats = "tensor(float)"
    ins = {e["name"]: (f"inputs[{i}]", e["shape"], floats) for i, e in enumerate(inputs)}
    outs = {}
    for i, s in enumerate(raw.get("state", [])):
        ins[s["input"]] = (f"state[{i}].input", s["shape"], floats)
        outs[s["output"]] = (f"state[{i}].output", s["shape"], floats)
    for i, o in enumerate(outputs):
        outs[o["name"]] = (f"outputs[{i}]", o["shape"], "tensor(int64)" if o["name"] == "action_index" else floats)
    return ins, outs


def load_contract(directory: Path | str) -> Contract:
    """The contract of an exported model directory, checked against its graph (module docstring).

    Raises:
        ContractError: One line naming the file (``contract.json`` or the graph) and the field, and what is
            allowed: no contract or graph there, a malformed contract, a graph that does not load, is not
            the one hashed in the contract, or takes or gives other inputs or outputs than it says.
    """
    directory = Path(directory)
    path = directory / "contract.json"
    if not path.is_file():
        raise ContractError(f"{directory}: no contract.json (make one with `flipper-rl export --policy P --out DIR`)")
    raw = _read(path)
    f = Fields(path)
    kind, period, names = check_fields(f, raw)
    model_path = directory / raw["model"]
    if not model_path.is_file():
        raise ContractError(f"{directory}: no {raw['model']} beside contract.json (field model)")
    try:
        blob = model_path.read_bytes()
    except OSError as exc:
        raise ContractError(f"{model_path}: unreadable ({exc.strerror or exc})") from None
    expected = raw.get("model_sha256")
    if expected is not None and hashlib.sha256(blob).hexdigest() != expected:
        raise ContractError(f"{model_path}: its sha256 {hashlib.sha256(blob).hexdigest()[:16]}... is not "
                            f"contract.json's model_sha256 {expected[:16]}...: this graph is not the one the "
                            "contract was exported with (export again)")
    session = _session(model_path, blob)
    ins, outs = _graph_io(raw, raw["inputs"], raw["outputs"])
    _match(f, raw["model"], "inputs", ins, session.get_inputs())
    _match(f, raw["model"], "outputs", outs, session.get_outputs())
    return Contract(directory, kind, period, tuple(raw["inputs"]), names, raw)
