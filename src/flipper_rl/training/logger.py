"""Scalar logs of a run: TensorBoard (``tb/``) and a long-format CSV (``metrics.csv``).

Keys are grouped as ``losses/*``, ``charts/*``, ``eval/*`` and ``perf/*``. The
CSV has one row per scalar (``step,key,value,wall_time``), so keys logged at
different rates coexist; :func:`read_metrics` turns it back into series. On
resume, rows (and TensorBoard events) after the checkpoint's step are dropped,
because the resumed run will log those steps again.
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np

from flipper_rl.storage import METRICS, TENSORBOARD, atomic_write_bytes, writing

CSV_NAME = METRICS
HEADER = ["step", "key", "value", "wall_time"]
RENAMED = {"losses/critic": "train/critic_loss", "losses/actor": "train/actor_loss",
           "losses/q_mean": "train/q_mean", "losses/bc": "train/bc_loss",
           "charts/episode_return": "train/episode_return", "charts/episode_length": "train/episode_length",
           "charts/success": "train/success", "charts/flips": "train/flip", "eval/success": "eval/success_rate",
           "eval/flips": "eval/flip_rate", "eval/flip": "eval/flip_rate", "charts/replay_size": "train/replay_size",
           "charts/dataset_size": "train/dataset_size", "charts/beta": "train/beta"}
"""Key names of runs written before the run skeleton, and what they are called now."""


class RunLogger:
    """Writes scalars to TensorBoard and CSV.

    Args:
        run_dir: Run directory.
        resume_step: When resuming, the checkpoint's step: later rows are purged.
        tensorboard: Also write TensorBoard events.
    """

    def __init__(self, run_dir: Path, resume_step: int | None = None,
                 tensorboard: bool = True) -> None:
        self.path = Path(run_dir) / CSV_NAME
        with writing(self.path, "log"):
            Path(run_dir).mkdir(parents=True, exist_ok=True)
            if resume_step is not None and self.path.exists():
                _truncate_csv(self.path, resume_step)
            new = not self.path.exists()
            self._file = open(self.path, "a", newline="")  # closed in close()
            self._csv = csv.writer(self._file, lineterminator="\n")
            if new:
                self._csv.writerow(HEADER)
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter  # slow import: only when used

            purge = None if resume_step is None else resume_step + 1
            try:
                with writing(Path(run_dir) / TENSORBOARD, "TensorBoard log"):
                    self.tb = SummaryWriter(str(Path(run_dir) / TENSORBOARD), purge_step=purge, flush_secs=10)
            except BaseException:
                self._file.close()
                raise

    def log(self, step: int, scalars: dict[str, float]) -> None:
        """Record ``scalars`` at env step ``step`` (non-finite values are kept in the CSV).

        Raises:
            StorageError: The OS refused the write (a full disk, ...).
        """
        now = time.time()
        with writing(self.path, "log"):
            for key, value in scalars.items():
                value = float(value)
                self._csv.writerow([step, key, repr(value), f"{now:.3f}"])
                if self.tb is not None and math.isfinite(value):
                    self.tb.add_scalar(key, value, step)
            self._file.flush()

    def close(self) -> None:
        """Flush and close both outputs.

        Raises:
            StorageError: The OS refused the last rows (a full disk, ...).
        """
        try:
            with writing(self.path, "log"):
                self._file.close()
        finally:
            if self.tb is not None:
                self.tb.close()


def _parse(row: list[str]) -> tuple[int, str, float] | None:
    """(step, key, value) of a CSV row, None for a malformed one (a row torn by a kill)."""
    if len(row) != len(HEADER):
        return None
    try:
        return int(row[0]), row[1], float(row[2])
    except ValueError:
        return None


def _truncate_csv(path: Path, last_step: int) -> None:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    kept = [HEADER] + [r for r in rows[1:] if (p := _parse(r)) is not None and p[0] <= last_step]
    text = "".join(",".join(r) + "\n" for r in kept)
    atomic_write_bytes(path, lambda f: f.write(text.encode()))


def read_metrics(run_dir: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Series per key from a run's CSV: ``{key: (steps, values)}``.

    Raises:
        FileNotFoundError: If the run has no ``metrics.csv``.
    """
    path = Path(run_dir) / CSV_NAME
    if not path.is_file():
        raise FileNotFoundError(f"no {CSV_NAME} in run directory {run_dir}")
    series: dict[str, tuple[list[int], list[float]]] = {}
    with open(path, newline="") as f:
        reader = csv.reader(f)
        next(reader, None)  # header
        for row in reader:
            parsed = _parse(row)
            if parsed is None:  # torn by a kill mid-write: the next resume drops it
                continue
            step, key, value = parsed
            steps, values = series.setdefault(RENAMED.get(key, key), ([], []))
            steps.append(step)
            values.append(value)
    return {k: (np.asarray(s), np.asarray(v)) for k, (s, v) in series.items()}
