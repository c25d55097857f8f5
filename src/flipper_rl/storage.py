"""Files of a run: atomic writes, checkpoints with clear load errors, the run-directory layout.

A run directory holds ``config.json``, ``metrics.csv``, ``tb/``, ``summary.json``
and checkpoints: ``last.pt`` (everything needed to resume: networks, targets,
optimisers, replay contents as uint8, noise, RNG states, counters), ``best.pt``
(the policy of the best evaluation so far) and ``evals/step_*.pt`` (the policy
at every evaluation, for learning curves and time-to-target). Every file is
written to a temporary file, fsynced, then ``os.replace``d, so a run killed at
any moment leaves the previous complete file in place.

Every writer of the package (checkpoints, logs, figures, tables, videos, exports, bags) goes through
:func:`writing` (a folder the user names for an output first through :func:`check_output_dir`), so a
failure of the OS (a full disk, a folder that is a file, no permission) is one :class:`StorageError`
naming the path and the reason, with no temporary file left. A directory holding any of
:data:`RUN_FILES` holds a run (who may write in it: :mod:`flipper_rl.training.rundir`).

This module sits below everything that reads or writes runs (agents, the run
skeleton, policy loading) and imports nothing of the package.
"""

from __future__ import annotations

import errno
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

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
METRICS = "metrics.csv"
"""Scalar log of a run (:mod:`flipper_rl.training.logger`)."""
TENSORBOARD = "tb"
"""TensorBoard folder of a run."""
SB3_CONFIG = "sb3_config.json"
"""Config file of a Stable-Baselines3 baseline run (instead of ``config.json``)."""
SB3_MODEL = "model.zip"
"""Checkpoint of a Stable-Baselines3 baseline run."""
SB3_REPLAY = "replay.pkl"
"""Replay buffer of an off-policy Stable-Baselines3 baseline run."""
SB3_STATE = "sb3_state.json"
"""Wall-clock and last evaluation of a Stable-Baselines3 baseline run."""
FINAL_EVAL = "final_eval.json"
"""Written last by a sweep run: its final evaluation (the run is done)."""
RUN_FILES = (CONFIG, SB3_CONFIG, LAST, SB3_MODEL, SB3_REPLAY, BEST, EVALS, METRICS, TENSORBOARD, SUMMARY,
             SB3_STATE, FINAL_EVAL)
"""What a run of any kind (``flipper-rl train``, an SB3 baseline, a sweep run) writes in its directory:
a directory holding any of them holds a run, and a new run there would mix its files with that one's."""


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable, or lacks what is asked of it."""


class RunDirError(FileExistsError):
    """A directory already holds a run, or another process is training the run in it."""


class StorageError(OSError):
    """A file could not be written; the message is one line naming the path and the OS's reason."""


def _reason(exc: OSError, paths: tuple[Path, ...]) -> str:
    """The OS's reason for ``exc``, naming the path it concerns when that is not one of ``paths``
    (the file written and its temporary twin)."""
    code = errno.errorcode.get(exc.errno, "") if exc.errno else ""
    text = exc.strerror or str(exc) or type(exc).__name__
    if exc.filename is not None and Path(os.fsdecode(exc.filename)) not in paths:
        if isinstance(exc, FileExistsError | NotADirectoryError):  # a file where a folder must be
            return f"{os.fsdecode(exc.filename)} is a file, not a folder"
        text = f"{text}: {os.fsdecode(exc.filename)}"
    return f"{text} ({code})" if code else text


def _os_failure(exc: BaseException) -> OSError | None:
    """The OSError behind ``exc``: itself, or one it was raised from or during.

    ``torch.save`` catches the OSError of the file's ``write`` and raises an opaque
    ``RuntimeError: [enforce fail at inline_container.cc:...] unexpected pos ...`` from within it.
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, OSError):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


@contextmanager
def writing(path: Path | str, what: str = "", tmp: Path | None = None) -> Iterator[None]:
    """Turn the OS failures of the block (and torch's save error wrapping one) into a :class:`StorageError`.

    Args:
        path: The file the block writes (named in the message).
        what: What it is, for the message (``"checkpoint"``, ``"figure"``, ...).
        tmp: The temporary file the block writes in ``path``'s place (not named again).

    Raises:
        StorageError: ``cannot write WHAT PATH: REASON``.
    """
    path = Path(path)
    try:
        yield
    except (StorageError, RunDirError):
        raise
    except (OSError, RuntimeError) as exc:
        failure = _os_failure(exc)
        # torch's stream writer also fails without a Python OSError when its C++ side cannot write
        torch_write = any(mark in str(exc) for mark in ("inline_container", "PytorchStreamWriter"))
        if failure is None and not torch_write:
            raise
        paths = (path,) if tmp is None else (path, Path(tmp))
        reason = _reason(failure, paths) if failure is not None else f"the write failed ({exc})"
        raise StorageError(f"cannot write {what + ' ' if what else ''}{path}: {reason}") from exc


@contextmanager
def atomic_path(path: Path | str, what: str = "", keep_suffix: bool = False, parents: bool = False
                ) -> Iterator[Path]:
    """A temporary path beside ``path`` for the block to write; it replaces ``path`` when the block ends.

    A failure leaves ``path`` as it was (its previous version, or nothing) and no temporary file.

    Args:
        path: The file to write.
        what: What it is, for an error message.
        keep_suffix: Name the temporary file ``NAME.tmp.SUFFIX`` (for writers that pick the format
            from the suffix: images, videos, zips), not ``NAME.SUFFIX.tmp``.
        parents: Create the missing folders above ``path`` (outputs the user names).

    Raises:
        StorageError: The OS refused a write, naming ``path`` and the reason.
    """
    path = Path(path)
    tmp = path.with_name(f"{path.stem}.tmp{path.suffix}" if keep_suffix else path.name + ".tmp")
    try:
        with writing(path, what, tmp):
            if parents:
                path.parent.mkdir(parents=True, exist_ok=True)
            yield tmp
            os.replace(tmp, path)
    finally:
        with suppress(OSError):  # gone already after the replace; a removal that fails must not hide the cause
            tmp.unlink(missing_ok=True)


def check_output_dir(path: Path | str, what: str, probe: bool = False) -> Path:
    """``path`` as a folder the user names for an output (an export, a bag), before anything is written.

    Args:
        path: The folder.
        what: What goes there, for a message.
        probe: Make ``path`` (if new) and the folders above it that are missing, then remove them again:
            a folder the OS will not make (``/proc``, no permission) is refused before the work, not after.

    Raises:
        StorageError: ``path`` is empty or names no folder (``.``, ``..``), a folder above it is a file, or
            (``probe``) the OS refuses to make it.
    """
    text = os.fspath(path)
    if not text.strip() or Path(text).name in ("", ".", ".."):
        raise StorageError(f"cannot write {what} {text!r}: allowed: the name of a folder to write it to")
    path = Path(text)
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise StorageError(f"cannot write {what} {path}: {parent} is a file, not a folder")
            break
    if probe and not path.exists():
        made: list[Path] = []
        try:
            with writing(path, what):
                for folder in reversed([p for p in (path, *path.parents) if not p.exists()]):
                    folder.mkdir()
                    made.append(folder)
        finally:
            for folder in reversed(made):  # the deepest first
                with suppress(OSError):
                    folder.rmdir()
    return path


def atomic_write_bytes(path: Path, write, what: str = "", parents: bool = False) -> None:
    """Call ``write(file)`` on ``path + '.tmp'``, fsync, then atomically replace ``path``.

    Raises:
        StorageError: The OS refused a write (see :func:`atomic_path`).
    """
    with atomic_path(path, what, parents=parents) as tmp, open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())


def write_json(path: Path, data: Any) -> None:
    """Atomically write ``data`` as indented JSON."""
    atomic_write_bytes(path, lambda f: f.write(json.dumps(data, indent=2).encode() + b"\n"))


def write_text(path: Path | str, text: str, what: str = "") -> None:
    """Atomically write ``text`` (UTF-8) to ``path``, creating its folder (an output the user names)."""
    atomic_write_bytes(Path(path), lambda f: f.write(text.encode()), what, parents=True)


def save_figure(fig: Any, path: Path | str, dpi: int = 110) -> Path:
    """Atomically save a matplotlib figure to ``path`` (format from the suffix, PNG without one), creating its folder.

    Raises:
        StorageError: The OS refused a write.
        ValueError: A suffix matplotlib has no format for.
    """
    path = Path(path)
    with atomic_path(path, "figure", keep_suffix=True, parents=True) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix[1:].lower() or "png")
    return path


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Atomically save ``payload`` (tensors, numbers, strings, lists, dicts) to ``path``.

    Raises:
        StorageError: The OS refused a write (a full disk, ...); ``path`` keeps its previous version.
    """
    import torch  # here, so that the writers of torch-free code (bags) need no torch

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
    import torch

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
