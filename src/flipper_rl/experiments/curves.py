"""Learning curves over seeds: evaluation metrics against env steps and against wall-clock.

Runs whose directory names differ only by a seed suffix (``sac_s0``, ``sac_s1``, or
``..._seed3``) form one group, drawn as the mean over seeds with a band from the lowest to
the highest seed (past a seed's last evaluation, over the seeds still running); a group of
one run is a plain line. Every run skeleton run logs
``eval/*`` and ``perf/wall_s`` at each evaluation, so this works for every algorithm.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flipper_rl.storage import save_figure
from flipper_rl.training.logger import read_metrics

SEED_SUFFIX = re.compile(r"[_-](s|seed)\d+$")
"""What is stripped from a run directory's name to find its group."""


def group_name(run: Path | str) -> str:
    """The group of a run: its directory name without a trailing seed suffix."""
    return SEED_SUFFIX.sub("", Path(run).resolve().name)


def group_runs(run_dirs: Sequence[Path | str], labels: Sequence[str] | None = None) -> dict[str, list[Path]]:
    """Label -> runs: the given labels, else each directory's name without its seed suffix.

    Raises:
        ValueError: Labels that do not match the runs one to one.
    """
    if labels is not None and len(labels) != len(run_dirs):
        raise ValueError("labels must match run_dirs one to one")
    groups: dict[str, list[Path]] = {}
    for i, run in enumerate(run_dirs):
        groups.setdefault(labels[i] if labels is not None else group_name(run), []).append(Path(run))
    return groups


LINE_STYLES = ("-", "--", ":", "-.")
"""Past ten groups the colour cycle repeats, so the line style tells those groups apart."""


def group_style(index: int) -> tuple[str, str]:
    """(colour, line style) of the ``index``-th group: distinct for the first 40 groups."""
    return f"C{index % 10}", LINE_STYLES[(index // 10) % len(LINE_STYLES)]


def _series(run: Path, metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(env steps, wall-clock s, values) of ``metric`` at each evaluation of ``run``."""
    metrics = read_metrics(run)
    if metric not in metrics:
        have = sorted(k for k in metrics if k.startswith("eval/"))
        raise ValueError(f"run {run} has no {metric!r} rows; it has {have}")
    steps, values = metrics[metric]
    wall_steps, wall = metrics.get("perf/wall_s", (np.array([]), np.array([])))
    walls = np.interp(steps, wall_steps, wall) if len(wall) else np.full(len(steps), np.nan)
    return steps, walls, values


def band(xs: list[np.ndarray], ys: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean, min and max over the runs that reached each point of a common grid (a run that
    stopped earlier drops out of the statistics past its last evaluation).

    The grid starts at the latest first evaluation: before it some seeds have no value yet, and a
    mean over whichever seed happened to be evaluated a few steps earlier would draw that one
    seed's value as the setting's (evaluations land a few steps apart: 5,009 and 5,077).
    """
    start = max(x[0] for x in xs)
    grid = np.unique(np.concatenate([x[x >= start] for x in xs]))
    stack = np.stack([np.where(grid <= x[-1], np.interp(grid, x, y), np.nan)  # every run starts by grid[0]
                      for x, y in zip(xs, ys, strict=True)])
    return grid, np.nanmean(stack, 0), np.nanmin(stack, 0), np.nanmax(stack, 0)


def runs_figure(run_dirs: Sequence[Path | str], figsize: tuple[float, float], what: str,
                labels: Sequence[str] | None = None) -> tuple[dict[str, list[Path]], Figure]:
    """The groups of ``run_dirs`` (:func:`group_runs`) and an empty figure to draw them on.

    Raises:
        ValueError: No run given (naming ``what`` asked for one), or labels of the wrong length.
    """
    if not run_dirs:
        raise ValueError(f"{what} needs at least one run directory")
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return group_runs(run_dirs, labels), fig


def plot_curves(run_dirs: Sequence[Path | str], out_png: Path | str, metrics: Sequence[str] = (
        "eval/success_rate", "eval/return")) -> Path:
    """One row per metric, columns: against env steps, against wall-clock minutes.

    Raises:
        FileNotFoundError: A run directory without ``metrics.csv``.
        StorageError: ``out_png`` cannot be written (naming it and the OS's reason).
        ValueError: No run given, or a run without the metric.
    """
    groups, fig = runs_figure(run_dirs, (12, 4 * len(metrics)), "plot_curves")
    axes = np.atleast_2d(fig.subplots(len(metrics), 2))
    for row, metric in enumerate(metrics):
        for i, (name, runs) in enumerate(groups.items()):
            series = [_series(run, metric) for run in runs]
            label = name if len(runs) == 1 else f"{name} ({len(runs)} seeds)"
            for col, x_of in enumerate((lambda s: s[0], lambda s: s[1] / 60.0)):
                ax = axes[row, col]
                xs = [x_of(s) for s in series]
                if any(np.isnan(x).any() for x in xs):
                    continue  # runs from before wall-clock logging have no time axis
                grid, mean, lo, hi = band(xs, [s[2] for s in series])
                color, style = group_style(i)
                ax.plot(grid, mean, color=color, ls=style, label=label, lw=1.5)
                if len(runs) > 1:
                    ax.fill_between(grid, lo, hi, color=color, alpha=0.2, lw=0)
        for col, xlabel in enumerate(("env steps", "wall-clock (min)")):
            ax = axes[row, col]
            ax.set_xlabel(xlabel)
            ax.set_ylabel(metric)
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=8)
    return save_figure(fig, out_png, dpi=110)
