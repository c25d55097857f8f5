"""The paper's figures 4/5 (critic loss, Q value vs training steps) for any set of runs.

Runs whose directory names differ only by a seed suffix (``sac_s0``, ``sac_s1``; or runs given
the same label) are drawn as one band: the mean over seeds and the lowest-highest seed, as
:mod:`flipper_rl.experiments.curves` does for the evaluation curves.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flipper_rl.experiments.curves import band, group_style, runs_figure
from flipper_rl.storage import save_figure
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


def _draw(ax, series: list[tuple[np.ndarray, np.ndarray]], color: str, style: str, label: str,
          marker: str = "") -> None:
    """One run as a line (``marker``: as markers); several as their mean and min-max band."""
    if len(series) == 1:
        ax.plot(*series[0], marker or style, color=color, label=label, lw=1.2, ms=4)
        return
    grid, mean, lo, hi = band([x for x, _ in series], [y for _, y in series])
    ax.plot(grid, mean, marker or style, color=color, label=label, lw=1.2, ms=4)
    ax.fill_between(grid, lo, hi, color=color, alpha=0.2, lw=0)


def plot_runs(run_dirs: Sequence[Path | str], out_png: Path | str,
              labels: Sequence[str] | None = None) -> Path:
    """Plot critic loss (log y), Q value, episode return and success of each run (or seed band).

    One labelled curve per group of runs (:func:`~flipper_rl.experiments.curves.group_runs`).
    Evaluation returns / success appear as markers.

    Raises:
        FileNotFoundError: A run directory without ``metrics.csv``.
        StorageError: ``out_png`` cannot be written (naming it and the OS's reason).
        ValueError: No run given, or labels of the wrong length.
    """
    groups, fig = runs_figure(run_dirs, (12, 8), "plot_runs", labels)
    axes = fig.subplots(2, 2).ravel()
    for i, (label, runs) in enumerate(groups.items()):
        all_metrics = [read_metrics(run) for run in runs]
        shown = label if len(runs) == 1 else f"{label} ({len(runs)} seeds)"
        color, style = group_style(i)
        for ax, (key, title, logy, window) in zip(axes, PANELS, strict=True):
            ax.set_title(title)
            series, evals = [], []
            eval_key = {"train/episode_return": "eval/return", "train/success": "eval/success_rate"}.get(key)
            for metrics in all_metrics:
                own = key if key in metrics else FALLBACK.get(key, key)
                if own in metrics:
                    steps, values = metrics[own]
                    if logy:
                        keep = values > 0
                        steps, values = steps[keep], values[keep]
                    if len(steps):
                        series.append((steps, _smooth(values, window)))
                if eval_key in metrics:
                    evals.append(metrics[eval_key])
            if series:
                _draw(ax, series, color, style, shown)
            if evals:
                _draw(ax, evals, color, style, f"{shown} (eval)", marker="o")
            if logy:
                ax.set_yscale("log")
    for ax in axes:
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
    return save_figure(fig, out_png, dpi=110)
