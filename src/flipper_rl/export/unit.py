"""An export as one unit: where it may go, and its files written together or not at all.

:func:`check_target` refuses, before anything is written, an ``--out`` that names no folder, lies under a file,
is a file, holds a run of any kind (:func:`flipper_rl.training.rundir.refuse_run_dirs`: a training run, an
SB3 baseline, a sweep), holds anything that is not an export (a robustness matrix, a user's files), or holds
an export already (unless ``force``). :func:`atomic_dir` writes the files into a temporary folder beside the
target and renames it into place (the old export, if any, exchanged with it in one ``renameat2`` where the OS
has one, else moved aside first): a process killed at any moment leaves the old export whole or the new one,
never a mix, and a refused or failed export leaves nothing (not even the folders it would have made).
"""

from __future__ import annotations

import ctypes
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from flipper_rl.storage import StorageError, check_output_dir, writing

EXPORT_FILES = ("policy.onnx", "contract.json", "model_card.json")
"""What an export folder holds."""
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


class OutError(ValueError):
    """The output folder may not take this export (one line naming it and why)."""


def check_target(out: Path | str, force: bool = False) -> Path:
    """The folder an export may be written to (module docstring); leaves nothing written.

    Args:
        out: The folder asked for (it need not exist).
        force: Replace an export already there.

    Raises:
        StorageError: ``out`` names no folder, lies under a file, or the OS will not make it.
        RunDirError: ``out`` holds a run of any kind.
        OutError: ``out`` is a file, holds other files than an export, or an export without ``force``.
    """
    from flipper_rl.training.rundir import refuse_run_dirs

    path = check_output_dir(out, "export", probe=True)
    if path.exists() and not path.is_dir():
        raise OutError(f"{path} is a file; allowed: a new folder, an empty one, or an export (with --force)")
    if not path.is_dir():
        return path
    refuse_run_dirs(path)
    held = sorted(p.name for p in path.iterdir())
    other = [n for n in held if n not in EXPORT_FILES]
    if other or (held and "contract.json" not in held):
        shown = ", ".join(other[:4] or held) + (", ..." if len(other) > 4 else "")
        raise OutError(f"{path} holds files that are not an export ({shown}); allowed: a new folder, an empty one, "
                       "or an export (with --force)")
    if held and not force:
        raise OutError(f"{path} holds an export already ({', '.join(held)}); pass --force to replace it")
    return path


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders in one step (Linux ``renameat2(RENAME_EXCHANGE)``); False where the OS cannot."""
    func = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if func is None:
        return False
    if func(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):  # a file system without it
        return False
    raise OSError(code, os.strerror(code), os.fsdecode(b))


def _put(tmp: Path, path: Path) -> None:
    """``tmp`` in ``path``'s place: renamed (over an empty or absent folder) or exchanged with the old one."""
    if not path.exists() or not any(path.iterdir()):
        os.replace(tmp, path)
    elif _exchange(tmp, path):
        shutil.rmtree(tmp)  # the old export, now at the temporary name
    else:
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
        os.replace(path, old / path.name)
        os.replace(tmp, path)
        shutil.rmtree(old)
    _fsync(path.parent)


@contextmanager
def atomic_dir(path: Path | str, what: str = "export") -> Iterator[Path]:
    """A new temporary folder beside ``path`` for the block to fill; it takes ``path``'s place when the
    block ends (module docstring). A failure removes it, and the folders above ``path`` it made.

    Raises:
        StorageError: The OS refused a write, naming ``path`` and the reason.
    """
    path = Path(path)
    made = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
    tmp = None
    try:
        with writing(path, what):
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
            yield tmp
            for file in tmp.iterdir():
                _fsync(file)
            _fsync(tmp)
            _put(tmp, path)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        for folder in made:  # nearest first
            with suppress(OSError):
                folder.rmdir()
        raise


__all__ = ["EXPORT_FILES", "OutError", "StorageError", "atomic_dir", "check_target"]
