"""A run directory's life cycle: a new run, a resumed one, one killed before its first checkpoint.

See :mod:`flipper_rl.storage` for the files and :mod:`flipper_rl.training.run` for the loop.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from flipper_rl.storage import BEST, CONFIG, EVALS, LAST, SUMMARY, CheckpointError, load_checkpoint
from flipper_rl.training.config import RunConfig
from flipper_rl.training.logger import CSV_NAME
from flipper_rl.training.state import RESUME_KEYS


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


def open_run_dir(cfg: RunConfig, out: Path, resume: bool) -> tuple[dict[str, Any] | None, str]:
    """The checkpoint to resume from (None: start at step 0) and a note on what happens."""
    if not resume:
        for name in (LAST, CONFIG):
            if (out / name).exists():
                raise FileExistsError(f"{out} already holds a run ({name}); continue it with --resume {out} "
                                      "or pick a new directory")
        return None, f"new run in {out}"
    if (out / LAST).is_file():
        ckpt = load_checkpoint(out / LAST, require=RESUME_KEYS)
        check_resume(cfg, RunConfig.from_json(ckpt["config"]))
        return ckpt, f"resuming {out} from step {ckpt['run']['step']}"
    if not (out / CONFIG).is_file():
        raise CheckpointError(f"cannot resume {out}: it holds neither {LAST} nor {CONFIG}")
    # Killed before its first checkpoint: nothing to continue, so start over from its config.
    for stale in (CSV_NAME, SUMMARY):
        (out / stale).unlink(missing_ok=True)
    for stale in ("tb", EVALS):
        shutil.rmtree(out / stale, ignore_errors=True)
    (out / BEST).unlink(missing_ok=True)
    return None, f"{out} has no checkpoint yet: starting it again from its {CONFIG} (step 0)"
