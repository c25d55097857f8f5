"""A robot description as text: the complete TOML file it resolves to, and the fields two descriptions
differ in (what a fingerprint mismatch names)."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from flipper_rl.sim.robot_schema import SECTIONS, RobotDescription


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))


def to_toml(desc: RobotDescription) -> str:
    """Every value of ``desc`` as a robot file (schema defaults written out, the topology too), which loads
    back equal."""
    data = dataclasses.asdict(desc)
    lines = [f"name = {_toml_value(data['name'])}", f"source = {_toml_value(data['source'])}"]
    for key in SECTIONS:
        lines += ["", f"[{key}]", *(f"{k} = {_toml_value(v)}" for k, v in data[key].items())]
    return "\n".join(lines) + "\n"


def differences(a: RobotDescription, b: RobotDescription) -> list[str]:
    """The fields of the machine (:meth:`RobotDescription.machine`, what the fingerprint covers) in which
    ``a`` and ``b`` differ, each as ``'table.key=A vs B'``; [] exactly when their fingerprints agree."""
    da, db = a.machine(), b.machine()
    # a key only one of them states (the topology, left out at its default) counts as differing
    return [f"{key}.{k}={da[key].get(k)!r} vs {db[key].get(k)!r}" for key in SECTIONS
            for k in dict.fromkeys([*da[key], *db[key]]) if da[key].get(k) != db[key].get(k)]
