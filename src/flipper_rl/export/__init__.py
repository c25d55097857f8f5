"""Export a trained policy for a robot: ``policy.onnx``, ``contract.json`` and the model card.

``flipper-rl export --policy POLICY --out DIR`` calls :func:`export_policy_dir`. The runtime that
runs the result without torch or MuJoCo is :mod:`flipper_rl.deploy`. An export is one unit
(:mod:`flipper_rl.export.unit`): written beside ``DIR`` and renamed into place, its graph's sha256 in
``contract.json`` (``model_sha256``), opened by :func:`flipper_rl.deploy.load_contract` before it is.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from flipper_rl.export.unit import OutError, atomic_dir, check_target
from flipper_rl.storage import write_text

__all__ = ["OutError", "export_policy_dir", "load_for_export"]


def load_for_export(spec: str):
    """The policy of a shipped name, run directory or checkpoint, and its model card (None off the shelf).

    Raises:
        FileNotFoundError, CheckpointError: Nothing loadable there. ValueError: A reference controller
            (rules, no network: nothing to export).
    """
    from flipper_rl.agents.policies.load import load_controller
    from flipper_rl.control.reference import REFERENCE_CONTROLLERS
    from flipper_rl.control.shipped import shipped_policies

    if spec in REFERENCE_CONTROLLERS:
        raise ValueError(f"{spec!r} is a reference controller (rules, no network): it has nothing to export; allowed: "
                         f"a shipped policy ({', '.join(shipped_policies())}), a run directory or a checkpoint")

    policy = load_controller(spec).policy
    return policy, shipped_policies().get(spec)


def export_policy_dir(spec: str, out_dir: Path | str, check_batch: int = 64, seed: int = 0,
                      force: bool = False) -> dict[str, Any]:
    """Write ``policy.onnx``, ``contract.json`` (and ``model_card.json`` for a shipped controller) to
    ``out_dir`` as one unit, once the graph agrees under ONNX Runtime with torch on ``check_batch``
    random observations (the contract records the largest difference) and the deployed loader opens it.

    Args:
        spec: A shipped policy's name, a run directory or a checkpoint file.
        out_dir: A new folder, an empty one, or an export (replaced only with ``force``).
        check_batch, seed: The parity check's observations.
        force: Replace an export at ``out_dir``.

    Returns:
        The contract as written.

    Raises:
        StorageError, RunDirError, OutError: ``out_dir`` may not take it (nothing is written):
            :func:`flipper_rl.export.unit.check_target`, or the OS refused a write.
        FileNotFoundError, CheckpointError: ``spec`` is not loadable. ValueError: a reference
            controller, a policy kind that has no graph. RuntimeError: the check finds a
            difference above 1e-5.
    """
    from flipper_rl.deploy import load_contract
    from flipper_rl.export.contract import build_contract
    from flipper_rl.export.graph import export_onnx
    from flipper_rl.export.parity import compare, random_inputs

    out = check_target(out_dir, force)
    policy, card = load_for_export(spec)
    with atomic_dir(out) as tmp:
        names = export_onnx(policy, tmp / "policy.onnx")
        contract = build_contract(policy, names, card, source=str(spec))
        diff = compare(policy, tmp / "policy.onnx", random_inputs(policy, check_batch, seed))
        contract["export_check"] = {"observations": check_batch, "kind": "random", "seed": seed,
                                    "max_abs_diff": diff, "tolerance": 1e-5}
        if diff > 1e-5:
            raise RuntimeError(f"ONNX Runtime and torch differ by {diff:.3g} (> 1e-5) on {check_batch} observations")
        contract["model_sha256"] = hashlib.sha256((tmp / "policy.onnx").read_bytes()).hexdigest()
        write_text(tmp / "contract.json", json.dumps(contract, indent=1, default=_json))
        if card is not None:
            write_text(tmp / "model_card.json", json.dumps(card, indent=1))
        load_contract(tmp)  # what every user of the export will open it with
    return contract


def _json(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if hasattr(value, "to_json"):
        return value.to_json()
    raise TypeError(f"{type(value).__name__} is not JSON-able")
