"""The fields of ``contract.json`` the runtime relies on: their types, ranges and agreement with each other.

:func:`check_fields` is the field half of :func:`flipper_rl.deploy.contract.load_contract` (the other half
holds the contract against the graph). Every refusal is one :class:`ContractError` line, ``PATH: field NAME
...; allowed: ...``, through :mod:`flipper_rl.validation`'s checks of numbers.
"""

from __future__ import annotations

import re
from typing import Any, NoReturn

from flipper_rl.validation import check_number, show

FORMAT = "flipper_rl.deploy/1"
KINDS = ("actor", "q", "recurrent")
SIDES = ("front", "back")
ROLES = ("depth", "imu", "proprio")
"""The roles of the inputs the runtime feeds (an export's ``vector`` entries have no sensor behind them)."""
PERIOD_S = {"ge": 0.001, "le": 10.0}
"""Allowed control periods (s): training steps every 0.25 s; 0 or less would step without end."""
Q_NAMES = ("front_flipper_target", "rear_flipper_target")


def flipper_count(names: tuple[str, ...]) -> int:
    """How many flipper servos a contract's command components (``names``) start with: those named
    ``*_flipper_target`` (two pairs: 2; four flippers: 4)."""
    return next((i for i, n in enumerate(names) if not n.endswith("_flipper_target")), len(names))


class ContractError(ValueError):
    """A model directory that is missing a file or whose contract the runtime cannot use (one line)."""


class Fields:
    """Checks of one contract file's fields, each refusal naming the file and the field.

    Args:
        path: The ``contract.json`` checked.
    """

    def __init__(self, path) -> None:
        self.path = path

    def fail(self, field: str, problem: str) -> NoReturn:
        """Refuse ``field``: ``PATH: field FIELD PROBLEM``."""
        raise ContractError(f"{self.path}: field {field} {problem}")

    def get(self, obj: dict, key: str, field: str, kind: type | tuple = dict) -> Any:
        """``obj[key]``, which must be there and of ``kind`` (dict, list, str)."""
        if key not in obj:
            self.fail(field, f"is missing; allowed: {_name(kind)}")
        value = obj[key]
        if not isinstance(value, kind):
            self.fail(field, f"is {show(value)}; allowed: {_name(kind)}")
        return value

    def number(self, obj: dict | list, key: str | int, field: str, integer: bool = False, **limits: float
               ) -> float | int:
        """``obj[key]`` (a dict's key or a list's index), a finite number within ``limits`` (whole if ``integer``)."""
        if (key not in obj) if isinstance(obj, dict) else key >= len(obj):
            self.fail(field, "is missing; allowed: a number")
        try:
            return check_number(f"{field}", obj[key], integer=integer, **limits)
        except ValueError as exc:
            raise ContractError(f"{self.path}: field {exc}") from None

    def shape(self, obj: dict, field: str, rank: int | None = None) -> list[int]:
        """``obj["shape"]``: ``[-1, n, ...]`` (a batch axis, then sizes of at least 1)."""
        shape = self.get(obj, "shape", f"{field}.shape", list)
        if (not shape or shape[0] != -1 or any(type(n) is not int or n < 1 for n in shape[1:])
                or (rank is not None and len(shape) != rank)):
            rule = f"{rank} entries, " if rank else ""
            self.fail(f"{field}.shape", f"is {show(shape)}; allowed: {rule}-1 (the batch) then whole sizes >= 1")
        return shape


def _name(kind) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join({dict: "an object", list: "a list", str: "a string"}.get(k, k.__name__) for k in kinds)


def _depth(f: Fields, field: str, entry: dict) -> None:
    side = entry["name"].rsplit("_", 1)[0]
    if entry["name"] != f"{side}_depth" or side not in SIDES:
        f.fail(f"{field}.name", f"is {entry['name']!r}; allowed: {', '.join(s + '_depth' for s in SIDES)}")
    cam = f.get(entry, "camera", f"{field}.camera")
    size = {k: f.number(cam, k, f"{field}.camera.{k}", integer=True, ge=1, le=10_000)
            for k in ("frames", "height_px", "width_px")}
    for k in ("hfov_deg", "vfov_deg"):
        f.number(cam, k, f"{field}.camera.{k}", gt=0, lt=180)
    low = f.number(cam, "min_range_m", f"{field}.camera.min_range_m", ge=0, le=100)
    f.number(cam, "max_range_m", f"{field}.camera.max_range_m", gt=low, le=100)
    if entry["shape"] != [-1, *size.values()]:
        f.fail(f"{field}.shape", f"{entry['shape']} is not [-1, frames, height_px, width_px] = "
                                 f"{[-1, *size.values()]} of its camera")


def _imu(f: Fields, field: str, entry: dict) -> None:
    f.shape(entry, field, rank=2)
    if entry["shape"] != [-1, 6]:
        f.fail(f"{field}.shape", f"is {entry['shape']}; allowed: [-1, 6] (gyro x, y, z, specific force x, y, z)")
    f.number(f.get(entry, "averaging", f"{field}.averaging"), "readings", f"{field}.averaging.readings",
             integer=True, ge=1, le=1000)
    sat = f.get(entry, "saturation", f"{field}.saturation")
    for k in ("gyro_rad_s", "accel_mps2"):
        f.number(sat, k, f"{field}.saturation.{k}", gt=0)


def _inputs(f: Fields, raw: dict) -> list[dict]:
    inputs = f.get(raw, "inputs", "inputs", list)
    if not inputs:
        f.fail("inputs", "is []; allowed: the graph's inputs, each an object with name, shape, role")
    seen = set()
    for i, entry in enumerate(inputs):
        field = f"inputs[{i}]"
        if not isinstance(entry, dict):
            f.fail(field, f"is {show(entry)}; allowed: an object with name, shape, role")
        name, role = f.get(entry, "name", f"{field}.name", str), f.get(entry, "role", f"{field}.role", str)
        if name in seen:
            f.fail(f"{field}.name", f"{name!r} is given twice; allowed: one entry per graph input")
        seen.add(name)
        if role not in ROLES:
            f.fail(f"{field}.role", f"is {role!r}; allowed: {', '.join(ROLES)} (what the runtime feeds)")
        if role != "depth" and name != role:
            f.fail(f"{field}.name", f"is {name!r}; allowed: {role!r} (the runtime feeds its {role} by that name)")
        f.shape(entry, field)
        if role == "depth":
            _depth(f, field, entry)
        elif role == "imu":
            _imu(f, field, entry)
        else:
            f.number(entry, "angle_scale_rad", f"{field}.angle_scale_rad", gt=0, le=10)
    return inputs


def _continuous(f: Fields, raw: dict) -> tuple[str, ...]:
    outputs = f.get(raw, "outputs", "outputs", list)
    if len(outputs) != 2 or not all(isinstance(o, dict) for o in outputs):
        f.fail("outputs", f"is {show(outputs)}; allowed: two objects, action then command")
    for i, name in enumerate(("action", "command")):
        if outputs[i].get("name") != name:
            f.fail(f"outputs[{i}].name", f"is {show(outputs[i].get('name'))}; allowed: {name!r}")
    n = f.shape(outputs[0], "outputs[0]", rank=2)[1]
    if n < 2:
        f.fail("outputs[0].shape", f"is {outputs[0]['shape']}; allowed: [-1, n] with n >= 2 (the flippers first)")
    for k in ("low", "high"):
        bound = f.get(outputs[0], k, f"outputs[0].{k}", list)
        if len(bound) != n:
            f.fail(f"outputs[0].{k}", f"has {len(bound)} entries; allowed: {n}, one per action component")
        for j in range(n):
            f.number(outputs[0][k], j, f"outputs[0].{k}[{j}]", **({"ge": outputs[0]["low"][j]} if k == "high" else {}))
    comps = f.get(outputs[1], "components", "outputs[1].components", list)
    if f.shape(outputs[1], "outputs[1]", rank=2) != [-1, n] or len(comps) != n:
        f.fail("outputs[1].components", f"has {len(comps)} entries, shape {outputs[1]['shape']}; allowed: {n} and "
                                        f"[-1, {n}] (outputs[0]'s action components)")
    for j, c in enumerate(comps):
        field = f"outputs[1].components[{j}]"
        if not isinstance(c, dict):
            f.fail(field, f"is {show(c)}; allowed: an object with name, scale, offset")
        f.get(c, "name", f"{field}.name", str)
        f.number(c, "offset", f"{field}.offset")
        if f.number(c, "scale", f"{field}.scale") == 0:
            f.fail(f"{field}.scale", "is 0; allowed: a finite number other than 0 (the command is action * scale)")
    return tuple(c["name"] for c in comps)


def _discrete(f: Fields, raw: dict) -> tuple[str, ...]:
    d = f.get(raw, "discrete", "discrete")
    moves = f.get(d, "moves", "discrete.moves", list)
    if not moves or not all(isinstance(m, list) and len(m) == 2 for m in moves):
        f.fail("discrete.moves", f"is {show(moves)}; allowed: a non-empty list of [front, rear] moves")
    for i, move in enumerate(moves):
        for j in range(2):
            f.number(move, j, f"discrete.moves[{i}][{j}]", ge=-1, le=1)
    f.number(d, "step_rad", "discrete.step_rad", gt=0, le=3.2)
    f.number(d, "limit_rad", "discrete.limit_rad", gt=0, le=3.2)
    outputs = f.get(raw, "outputs", "outputs", list)
    if [o.get("name") if isinstance(o, dict) else o for o in outputs] != ["q_values", "action_index"]:
        f.fail("outputs", f"is {show(outputs)}; allowed: q_values then action_index")
    if f.shape(outputs[0], "outputs[0]", rank=2)[1] != len(moves):
        f.fail("outputs[0].shape", f"{outputs[0]['shape']} has not one value per move ({len(moves)} moves)")
    f.shape(outputs[1], "outputs[1]", rank=1)
    return Q_NAMES


def _state(f: Fields, raw: dict, kind: str) -> None:
    if kind == "recurrent" or "state" in raw:
        state = f.get(raw, "state", "state", list)
        if kind == "recurrent" and not state:
            f.fail("state", "is []; allowed: the LSTM's state, each an object with input, output, shape")
        for i, s in enumerate(state):
            if not isinstance(s, dict):
                f.fail(f"state[{i}]", f"is {show(s)}; allowed: an object with input, output, shape")
            f.get(s, "input", f"state[{i}].input", str)
            f.get(s, "output", f"state[{i}].output", str)
            f.shape(s, f"state[{i}]", rank=2)


def check_fields(f: Fields, raw: dict[str, Any]) -> tuple[str, float, tuple[str, ...]]:
    """Check every field of a contract the runtime uses.

    Returns:
        (kind, control period in s, the command components' names).

    Raises:
        ContractError: ``PATH: field NAME ...; allowed: ...`` for the first field that is wrong.
    """
    if raw.get("format") != FORMAT:
        f.fail("format", f"is {show(raw.get('format'))}; this runtime reads {FORMAT!r}")
    kind = raw.get("kind")
    if kind not in KINDS:
        f.fail("kind", f"is {show(kind)}; allowed: {', '.join(KINDS)}")
    model = f.get(raw, "model", "model", str)
    if model in ("", ".", "..") or "/" in model or "\\" in model:
        f.fail("model", f"is {model!r}; allowed: a file name beside contract.json (policy.onnx)")
    sha = raw.get("model_sha256")
    if sha is not None and not (isinstance(sha, str) and re.fullmatch(r"[0-9a-f]{64}", sha)):
        f.fail("model_sha256", f"is {show(sha)}; allowed: 64 lowercase hex digits (or no such field)")
    period = f.number(raw, "control_period_s", "control_period_s", **PERIOD_S)
    inputs = _inputs(f, raw)
    names = _discrete(f, raw) if kind == "q" else _continuous(f, raw)
    _state(f, raw, kind)
    for i, entry in enumerate(inputs):
        n = flipper_count(names)  # the env's proprioception: the angles, then the previous action's flipper part
        if entry["role"] == "proprio" and entry["shape"] != [-1, 2 * n]:
            f.fail(f"inputs[{i}].shape", f"is {entry['shape']}; allowed: [-1, {2 * n}] ({n} flipper angles "
                                         f"and the previous action's {n} flipper targets)")
    f.get(raw, "env_kwargs", "env_kwargs")
    robot = f.get(raw, "robot", "robot")
    f.get(robot, "name", "robot.name", str)
    f.get(robot, "fingerprint", "robot.fingerprint", str)
    return kind, period, names
