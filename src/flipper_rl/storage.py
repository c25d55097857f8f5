"""Files of a run: atomic writes, checkpoints with clear load errors, the run-directory layout.

A run directory holds ``config.json``, ``metrics.csv``, ``tb/``, ``summary.json``
and checkpoints: ``last.pt`` (everything needed to resume: networks, targets,
optimisers, replay contents as uint8, noise, RNG states, counters), ``best.pt``
(the policy of the best evaluation so far) and ``evals/step_*.pt`` (the policy
at every evaluation, for learning curves and time-to-target). Every file is
written to a temporary file, fsynced, then ``os.replace``d, so a run killed at
any moment leaves the previous complete file in place.

This module sits below everything that reads or writes runs (agents, the run
skeleton, policy loading) and imports nothing of the package.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

FORMAT = "flipper_rl.checkpoint"
VERSION = 2
"""Version written. 2: one ``policy`` entry describes the deployable policy for every algorithm."""
READABLE_VERSIONS = (1, 2)
"""Versions read (1: policy checkpoints of the first DDPG / DAgger code, e.g. old run dirs)."""
LAST = "last.pt"
"""Resumable checkpoint of a run directory."""
BEST = "best.pt"
"""Best-evaluation checkpoint of a run directory."""
CONFIG = "config.json"
"""Config file of a run directory."""
SUMMARY = "summary.json"
"""Final summary of a finished run."""
EVALS = "evals"
"""Folder of per-evaluation policy snapshots of a run directory."""
POLICY_KEYS = ("policy",)
"""Entries every checkpoint has (enough to rebuild the deployable policy)."""


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable, or lacks what is asked of it."""


def atomic_write_bytes(path: Path, write) -> None:
    """Call ``write(file)`` on ``path + '.tmp'``, fsync, then atomically replace ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json(path: Path, data: Any) -> None:
    """Atomically write ``data`` as indented JSON."""
    atomic_write_bytes(path, lambda f: f.write(json.dumps(data, indent=2).encode() + b"\n"))


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Atomically save ``payload`` (tensors, numbers, strings, lists, dicts) to ``path``."""
    data = {"format": FORMAT, "version": VERSION, **payload}
    atomic_write_bytes(path, lambda f: torch.save(data, f))


def load_checkpoint(path: Path, require: tuple[str, ...] = POLICY_KEYS) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: Checkpoint file.
        require: Entries that must be present.

    Raises:
        CheckpointError: Naming the path and whether it is missing, unreadable
            (truncated / corrupt), not a flipper_rl checkpoint, of another
            format version, or lacking required entries.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for damaged zips / pickles
        raise CheckpointError(
            f"checkpoint {path} is unreadable (truncated or corrupt file): "
            f"{type(exc).__name__}: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a flipper_rl checkpoint")
    if data.get("version") not in READABLE_VERSIONS:
        raise CheckpointError(f"checkpoint {path} has format version {data.get('version')}, "
                              f"this code reads versions {READABLE_VERSIONS}")
    missing = [k for k in require if k not in data]
    if missing:
        raise CheckpointError(f"checkpoint {path} lacks entries {missing} "
                              f"(kind {data.get('kind')!r})")
    return data


def find_checkpoint(path: Path) -> Path:
    """The checkpoint file for ``path``: itself if a file, else the run's best, else last.

    Raises:
        CheckpointError: If nothing suitable exists.
    """
    path = Path(path)
    if path.is_dir():
        for name in (BEST, LAST):
            if (path / name).is_file():
                return path / name
        raise CheckpointError(f"run directory {path} holds neither {BEST} nor {LAST}")
    if not path.exists():
        raise CheckpointError(f"checkpoint or run directory {path} does not exist")
    return path
