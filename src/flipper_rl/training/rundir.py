"""A run directory's life cycle: who may write in it, a new run, a resumed one, one killed before its
first checkpoint.

"This directory holds a run" is one notion for every kind of run (:func:`check_run_dir`:
``flipper-rl train``, SB3 baselines and the sweeps that run them ask it before writing); a
process training a run holds its directory's :class:`RunDirLock`, and a new run claims it by
creating its config file exclusively (:func:`create_exclusive`).

:func:`open_run_dir` only reads: it refuses a directory the request may not use and loads the
checkpoint to continue from. :func:`claim_run_dir` then writes, once the run's envs and agent
have accepted the config (so a refused request leaves nothing behind): a new run creates its
``config.json`` exclusively under the directory's lock, a resumed one rewrites it. A run killed
before its first checkpoint is started again from step 0 by a resume, with whatever config that
resume gives (a corrected ``--set`` or ``--env`` included).

See :mod:`flipper_rl.storage` for the files and :mod:`flipper_rl.training.run` for the loop.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from flipper_rl.storage import (
    BEST,
    CONFIG,
    EVALS,
    FINAL_EVAL,
    LAST,
    METRICS,
    RUN_FILES,
    SB3_CONFIG,
    SB3_MODEL,
    SB3_REPLAY,
    SB3_STATE,
    SUMMARY,
    TENSORBOARD,
    CheckpointError,
    RunDirError,
    load_checkpoint,
    write_json,
    writing,
)
from flipper_rl.training.config import RunConfig
from flipper_rl.training.state import RESUME_KEYS

try:
    import fcntl
except ImportError:  # Windows: no advisory locks, so no guard against two processes on one run
    fcntl = None


RUN_KINDS = {
    CONFIG: ("a flipper-rl train run", (CONFIG, LAST, BEST, EVALS, METRICS, TENSORBOARD, SUMMARY, FINAL_EVAL)),
    SB3_CONFIG: ("a Stable-Baselines3 baseline run",
                 (SB3_CONFIG, SB3_MODEL, SB3_REPLAY, SB3_STATE, METRICS, TENSORBOARD, FINAL_EVAL)),
}
"""Config file of each kind of run -> (what it is called, the files a run of that kind writes)."""


def run_files(out: Path | str) -> list[str]:
    """The :data:`RUN_FILES` that ``out`` holds, in that order (none: no run is there)."""
    out = Path(out)
    return [name for name in RUN_FILES if (out / name).exists()] if out.is_dir() else []


def show_files(names: list[str]) -> str:
    """``config.json, tb/`` for a message (folders with a slash)."""
    return ", ".join(f"{n}/" if n in (EVALS, TENSORBOARD) else n for n in names)


def describe_run(held: list[str]) -> str:
    """What a directory holding the run files ``held`` holds, for a message."""
    kinds = [name for config, (name, _) in RUN_KINDS.items() if config in held]
    return " and ".join(kinds) if kinds else "files of a run"


def check_run_dir(out: Path | str, config: str) -> list[str]:
    """The run files in ``out``, if they are those of a run of the kind whose config file is ``config``.

    The one notion of "this directory holds a run" of the package: ``flipper-rl train`` and SB3
    baselines (and so the sweeps that run them) ask it before they write in a directory.

    Args:
        out: The directory (it need not exist).
        config: :data:`CONFIG` or :data:`SB3_CONFIG`: the kind of run about to write there.

    Returns:
        The run files ``out`` holds (empty: no run is there).

    Raises:
        RunDirError: ``out`` holds files of another kind of run, or run files without their config
            file (a run that is not this kind's to continue), naming the path and what it holds.
    """
    held = run_files(out)
    kind, own = RUN_KINDS[config]
    if held and not any(name in held for name in RUN_KINDS):
        raise RunDirError(f"{out} already holds {show_files(held)} of another run, without its config file "
                          f"({' or '.join(RUN_KINDS)}); pick a new directory")
    if held and (config not in held or any(name not in own for name in held)):
        raise RunDirError(f"{out} already holds {describe_run(held)} ({show_files(held)}), which {kind} "
                          "cannot continue; pick a new directory")
    return held


def refuse_run_dirs(out: Path | str) -> None:
    """Refuse ``out`` as the folder of something that is not a run (a robustness matrix): by the rule of
    :func:`check_run_dir`, it holds a run, or a sub-folder of it does (a sweep's).

    Raises:
        RunDirError: Naming ``out`` and the run it holds (one line).
    """
    out = Path(out)
    held = run_files(out)
    if held:
        raise RunDirError(f"{out} already holds {describe_run(held)} ({show_files(held)}); pick a new directory")
    for inner in sorted(out.iterdir()) if out.is_dir() else []:
        if run_files(inner):
            raise RunDirError(f"{out} already holds the runs of a sweep ({inner.name}/ holds "
                              f"{describe_run(run_files(inner))}); pick a new directory")


def clear_run(out: Path | str, keep: tuple[str, ...]) -> None:
    """Remove the run files of ``out`` but ``keep`` (a run started again from its config, from step 0).

    Raises:
        StorageError: The OS refused a removal.
    """
    out = Path(out)
    for name in run_files(out):
        if name not in keep:
            with writing(out / name):
                if (out / name).is_dir():
                    shutil.rmtree(out / name)
                else:
                    (out / name).unlink()


def create_exclusive(path: Path, data: bytes, what: str = "") -> None:
    """Create ``path`` holding ``data``, failing if it exists: the atomic claim of a run directory.

    Two processes that both found the directory free cannot both create its config file, so one
    of them is refused here rather than both writing one run.

    Raises:
        RunDirError: ``path`` exists.
        StorageError: The OS refused the write (nothing is left at ``path``).
    """
    path = Path(path)
    with writing(path, what):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            raise RunDirError(f"{path.parent} already holds a run ({path.name} appeared while this one "
                              "was starting); pick a new directory") from None
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
        except BaseException:
            path.unlink(missing_ok=True)  # a half-written claim would block the directory for good
            raise


class RunDirLock:
    """An exclusive lock on a run directory, held by the process training the run in it.

    The lock is the OS's (``flock`` on the directory itself: no lock file to go stale), so it ends
    with the process however that ends; a second process refused it knows the run is live, and a
    directory whose lock is free holds a run nobody is writing.

    Args:
        out: The run directory (it must exist when :meth:`acquire` is called).
    """

    def __init__(self, out: Path | str) -> None:
        self.out = Path(out)
        self._fd: int | None = None

    def acquire(self) -> None:
        """Take the lock (again a no-op once held).

        Raises:
            RunDirError: Another process holds it.
        """
        if self._fd is not None or fcntl is None:
            return
        with writing(self.out, "run directory (its lock)"):
            fd = os.open(self.out, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise RunDirError(f"{self.out} is being trained by another process right now; wait for it to end "
                              "or pick a new directory") from None
        self._fd = fd

    def release(self) -> None:
        """Let the lock go (closing the descriptor releases it)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunDirLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()




def check_resume(given: RunConfig, saved: RunConfig) -> None:
    """Refuse a resume whose config changes more than :meth:`RunConfig.resume_may_change` allows.

    Raises:
        ValueError: Naming the fields that differ.
    """
    if given.algo != saved.algo:
        raise ValueError(f"cannot resume: the run is algo={saved.algo!r}, not {given.algo!r}")
    allowed = given.resume_may_change()
    got, had = given.leaves(), saved.leaves()
    diff = [p for p in had if p not in allowed
            and getattr(got[p][0], got[p][1].name) != getattr(had[p][0], had[p][1].name)]
    if diff:
        raise ValueError(f"cannot resume with a different config: {diff} differ from the saved run "
                         f"(only {list(allowed)} may change)")


def refuse_new_run(out: Path) -> None:
    """Refuse a new run into ``out`` if it holds a run of any kind, saying what it holds and what to do.

    Raises:
        RunDirError: Naming ``out``, the run files it holds and how to continue that run.
    """
    held = check_run_dir(out, CONFIG)
    if not held:
        return
    if LAST in held:
        how = f"continue it with --resume {out}"
    else:
        how = f"it has no checkpoint yet, so --resume {out} starts it again from step 0 (with any --set given)"
    raise RunDirError(f"{out} already holds a run ({show_files(held)}); {how}, or pick a new directory")


def open_run_dir(cfg: RunConfig, out: Path, resume: bool) -> tuple[dict[str, Any] | None, str]:
    """The checkpoint to resume from (None: start at step 0) and a note on what happens; writes nothing.

    Raises:
        RunDirError: A new run into a directory holding a run; a resume of a directory holding
            another kind of run.
        CheckpointError: A resume of a directory with nothing to resume, or a corrupt checkpoint.
        ValueError: A resume config that changes fixed fields.
    """
    if not resume:
        refuse_new_run(out)
        return None, f"new run in {out}"
    held = check_run_dir(out, CONFIG)
    if LAST in held:
        ckpt = load_checkpoint(out / LAST, require=RESUME_KEYS)
        check_resume(cfg, RunConfig.from_json(ckpt["config"]))
        return ckpt, f"resuming {out} from step {ckpt['run']['step']}"
    if CONFIG not in held:
        raise CheckpointError(f"cannot resume {out}: it holds neither {LAST} nor {CONFIG}")
    # Killed before its first checkpoint: nothing to continue, so start over with the given config.
    return None, f"{out} has no checkpoint yet: starting it again from its {CONFIG} (step 0)"


def claim_run_dir(cfg: RunConfig, out: Path, lock: RunDirLock, resume: bool, ckpt: dict[str, Any] | None) -> None:
    """Take ``out`` for the run and write its ``config.json`` (after every check of the request).

    A new run creates the directory, takes its lock, looks again (a run may have started there since
    :func:`open_run_dir`) and creates ``config.json`` exclusively; a run resumed without a checkpoint
    loses the files of its first try (logs, snapshots), so that it starts again as a new run would.

    Raises:
        RunDirError: Another process holds the directory, or a run started there meanwhile.
        StorageError: The OS refused a write.
    """
    if not resume:
        with writing(out, "run directory"):
            out.mkdir(parents=True, exist_ok=True)
        lock.acquire()
        refuse_new_run(out)
        create_exclusive(out / CONFIG, json.dumps(cfg.to_json(), indent=2).encode() + b"\n", "run config")
        return
    lock.acquire()
    if ckpt is None:
        clear_run(out, keep=(CONFIG,))
    write_json(out / CONFIG, cfg.to_json())
