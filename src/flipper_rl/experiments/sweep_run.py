"""One run of a sweep: what it trains (:class:`SweepRun`, :class:`Sweep`) and its result file.

The lowest of the sweep's modules: the spec (:mod:`~flipper_rl.experiments.sweep_spec`), its checks
(:mod:`~flipper_rl.experiments.sweep_checks`), the sweep itself (:mod:`~flipper_rl.experiments.sweep`)
and the report all use these, and this module uses none of them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flipper_rl.storage import FINAL_EVAL
from flipper_rl.training.config import make_config
from flipper_rl.training.overrides import replace_fields
from flipper_rl.validation import show


def one_line(text: Any) -> str:
    """``text`` on one line (a library's message may span several; a refusal is one line)."""
    return " ".join(str(text).split())


# --- result files ----------------------------------------------------------------------------
def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def final_eval_problem(data: Any) -> str | None:
    """What is wrong with the contents of a ``final_eval.json`` (None: the shape :func:`run_one` writes)."""
    if not isinstance(data, dict):
        return f"not a JSON object but {show(data, 40)}"
    steps, wall, evals = data.get("steps"), data.get("wall_s"), data.get("eval")
    if not (isinstance(steps, int) and not isinstance(steps, bool) and steps >= 0):
        return f"steps={show(steps, 40)} is not a whole number >= 0"
    if not (_is_number(wall) and math.isfinite(wall) and wall >= 0):
        return f"wall_s={show(wall, 40)} is not a number >= 0"
    if not isinstance(evals, dict):
        return f"eval={show(evals, 40)} is not an object of terrain -> statistics"
    for terrain, stats in evals.items():
        if not isinstance(stats, dict):
            return f"eval[{terrain!r}]={show(stats, 40)} is not an object of statistics"
        for key, value in stats.items():
            if value is not None and not _is_number(value):
                return f"eval[{terrain!r}][{key!r}]={show(value, 40)} is not a number"
    return None


def read_final_eval(run_dir: Path | str) -> dict[str, Any] | None:
    """A sweep run's final evaluation, or None if it has none (yet).

    Raises:
        ValueError: A ``final_eval.json`` that cannot be read, is not JSON, or not of the shape
            :func:`run_one` writes, naming the file and what is wrong (one line).
    """
    path = Path(run_dir) / FINAL_EVAL
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_bytes().decode())
    except (OSError, ValueError) as exc:  # ValueError: JSONDecodeError and UnicodeDecodeError
        raise ValueError(f"{path}: not readable JSON ({one_line(exc)})") from None
    problem = final_eval_problem(data)
    if problem is not None:
        raise ValueError(f"{path}: {problem}")
    return data


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: what to train, with which seed, where."""

    name: str
    preset: str | None
    algo: str | None
    overrides: dict[str, Any]
    seed: int
    terrain: str | None
    out: Path
    threads: int
    eval_episodes: int
    eval_terrains: tuple[str, ...]
    sb3: str | None = None
    cpus: float = 1.0
    """Ray CPUs the run reserves (the spec's ``cpus`` of the run, else ``cpus_per_run``)."""

    def config(self):
        """The run's config (a RunConfig, or an SB3Config for a baseline), built from the spec.

        Never the config its directory saved: a try that failed (before its first checkpoint)
        saved the config it failed with, and a corrected spec must be what the next try trains. A
        checkpoint's config is compared with this one (by :func:`load_sweep`, and again by the
        trainer), so a resume cannot change what the run is.
        """
        if self.sb3 is not None:
            from flipper_rl.integrations.sb3.baseline import sb3_config_from

            cfg = sb3_config_from({**self.overrides, "algo": self.sb3, "seed": self.seed,
                                   "torch_threads": self.threads})
            if self.terrain is not None:
                cfg.env_kwargs = {**cfg.env_kwargs, "terrain": self.terrain}
            return cfg
        cfg = make_config(self.preset, self.algo, overrides={**self.overrides, "seed": self.seed,
                                                             "torch_threads": self.threads})
        if self.terrain is not None:
            cfg = replace_fields(cfg, {"env_kwargs": {**cfg.env.env_kwargs, "terrain": self.terrain}})
        return cfg

    @property
    def done(self) -> bool:
        """Whether the run has a readable final evaluation (a damaged one is done again)."""
        try:
            return read_final_eval(self.out) is not None
        except ValueError:
            return False


@dataclass(frozen=True)
class Sweep:
    """A parsed spec: its runs and how many CPUs each reserves."""

    runs: tuple[SweepRun, ...]
    cpus_per_run: float = 1.0
    """The default of the runs' ``cpus``."""
    extra: dict[str, Any] = field(default_factory=dict)
