"""The paper's figures 4/5 (critic loss, Q value vs training steps) for any set of runs."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flipper_rl.training.logger import read_metrics

PANELS = (
    ("train/critic_loss", "Critic loss (log scale; imitation runs: BC loss)", True, 1),
    ("train/q_mean", "Q value", False, 1),
    ("train/episode_return", "Episode return (training, 10-episode mean)", False, 10),
    ("train/success", "Success rate (training, 20-episode mean)", False, 20),
)
"""(key, title, log y, moving-average window) of each panel."""
FALLBACK = {"train/critic_loss": "train/bc_loss"}
"""Key plotted in a panel for runs that lack its own (imitation runs have no critic)."""


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(values) < 2:
        return values
    csum = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (csum[idx] - csum[lo]) / (idx - lo)


def plot_runs(run_dirs: Sequence[Path | str], out_png: Path | str,
              labels: Sequence[str] | None = None) -> Path:
    """Plot critic loss (log y), Q value, episode return and success of each run.

    One labelled curve per run (label: the run directory's name unless
    ``labels`` is given). Evaluation returns / success appear as markers.

    Raises:
        FileNotFoundError: A run directory without ``metrics.csv``.
        ValueError: No run given, or labels of the wrong length.
    """
    if not run_dirs:
        raise ValueError("plot_runs needs at least one run directory")
    if labels is not None and len(labels) != len(run_dirs):
        raise ValueError("labels must match run_dirs one to one")
    fig = Figure(figsize=(12, 8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2).ravel()
    for i, run in enumerate(run_dirs):
        metrics = read_metrics(Path(run))
        label = labels[i] if labels is not None else Path(run).resolve().name
        color = f"C{i % 10}"
        for ax, (key, title, logy, window) in zip(axes, PANELS, strict=True):
            ax.set_title(title)
            key = key if key in metrics else FALLBACK.get(key, key)
            if key in metrics:
                steps, values = metrics[key]
                if logy:
                    keep = values > 0
                    steps, values = steps[keep], values[keep]
                ax.plot(steps, _smooth(values, window), color=color, label=label, lw=1.2)
            eval_key = {"train/episode_return": "eval/return",
                        "train/success": "eval/success_rate"}.get(key)
            if eval_key in metrics:
                ax.plot(*metrics[eval_key], "o", color=color, ms=4,
                        label=f"{label} (eval)")
            if logy:
                ax.set_yscale("log")
    for ax in axes:
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
