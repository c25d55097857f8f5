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

from flipper_rl.training.checkpoint import atomic_write_bytes

CSV_NAME = "metrics.csv"
HEADER = ["step", "key", "value", "wall_time"]


class RunLogger:
    """Writes scalars to TensorBoard and CSV.

    Args:
        run_dir: Run directory.
        resume_step: When resuming, the checkpoint's step: later rows are purged.
        tensorboard: Also write TensorBoard events.
    """

    def __init__(self, run_dir: Path, resume_step: int | None = None,
                 tensorboard: bool = True) -> None:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        self.path = Path(run_dir) / CSV_NAME
        if resume_step is not None and self.path.exists():
            _truncate_csv(self.path, resume_step)
        new = not self.path.exists()
        self._file = open(self.path, "a", newline="")  # closed in close()
        self._csv = csv.writer(self._file)
        if new:
            self._csv.writerow(HEADER)
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter  # slow import: only when used

            purge = None if resume_step is None else resume_step + 1
            self.tb = SummaryWriter(str(Path(run_dir) / "tb"), purge_step=purge, flush_secs=10)

    def log(self, step: int, scalars: dict[str, float]) -> None:
        """Record ``scalars`` at env step ``step`` (non-finite values are kept in the CSV)."""
        now = time.time()
        for key, value in scalars.items():
            value = float(value)
            self._csv.writerow([step, key, repr(value), f"{now:.3f}"])
            if self.tb is not None and math.isfinite(value):
                self.tb.add_scalar(key, value, step)
        self._file.flush()

    def close(self) -> None:
        """Flush and close both outputs."""
        self._file.close()
        if self.tb is not None:
            self.tb.close()


def _truncate_csv(path: Path, last_step: int) -> None:
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f)]
    kept = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) <= last_step]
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
        for row in csv.DictReader(f):
            steps, values = series.setdefault(row["key"], ([], []))
            steps.append(int(row["step"]))
            values.append(float(row["value"]))
    return {k: (np.asarray(s), np.asarray(v)) for k, (s, v) in series.items()}
