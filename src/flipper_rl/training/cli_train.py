"""Command-line hooks: ``train``, ``plot`` and ``bench update``.

Mount them on the project's CLI with :func:`register`::

    app = typer.Typer(); bench_app = typer.Typer(); app.add_typer(bench_app, name="bench")
    register(app, bench_app)
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from flipper_rl.agents.config import PRESETS, AgentConfig, apply_sets, make_config
from flipper_rl.training.checkpoint import CONFIG, CheckpointError


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def build_train_config(preset: str, net: str | None, total_steps: int | None, seed: int | None,
                       env: str | None, sets: list[str], resume: Path | None) -> AgentConfig:
    """The config a ``train`` invocation asks for (a resumed run starts from its config.json).

    Raises:
        ValueError: Bad preset, field or value; a resume dir without config.json.
    """
    direct = {k: v for k, v in (("net", net), ("total_steps", total_steps), ("seed", seed),
                                ("env_id", env)) if v is not None}
    if resume is None:
        return make_config(preset, overrides=direct, sets=sets)
    path = resume / CONFIG
    if not path.is_file():
        raise ValueError(f"cannot resume {resume}: no {CONFIG} there")
    cfg = AgentConfig.from_json(json.loads(path.read_text()))
    return apply_sets(cfg, [f"{k}={v}" for k, v in direct.items()] + list(sets))


def _train_climb(net, total_steps, seed, env, sets, out, resume) -> None:
    """``train --preset climb``: DAgger (see :mod:`flipper_rl.training.dagger`)."""
    from flipper_rl.training.dagger import climb_config, train_climb

    if env is not None or total_steps is not None:
        _fail("--env and --total-steps do not apply to --preset climb (it trains on the stairs for "
              "--set iterations=N rounds of --set episodes_per_iteration=M episodes)")
    try:
        cfg = climb_config(seed, net, sets)
        summary = train_climb(cfg, resume or out, resume=resume is not None)
    except (ValueError, CheckpointError) as exc:
        _fail(str(exc))
    typer.echo(json.dumps(summary))


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add ``train`` and ``plot`` to ``app`` and ``update`` to ``bench_app``."""

    @app.command("train")
    def train_cmd(
        preset: Annotated[str, typer.Option(
            help=f"Config preset: {', '.join(PRESETS)} (DDPG), or climb (DAgger from the scripted expert; "
                 "its --set fields are ClimbConfig's).")] = "fast",
        net: Annotated[str | None, typer.Option(help="Conv branches: 2d or 3d.")] = None,
        total_steps: Annotated[int | None, typer.Option(help="Env steps to train for.")] = None,
        seed: Annotated[int | None, typer.Option(help="Seed of every random draw.")] = None,
        out: Annotated[Path | None, typer.Option(help="New run directory (runs/NAME).")] = None,
        resume: Annotated[Path | None, typer.Option(help="Continue the run in this dir.")] = None,
        env: Annotated[str | None, typer.Option(help="Gymnasium id (default: stairs).")] = None,
        set_: Annotated[list[str] | None,
                        typer.Option("--set", help="Override field=value (repeatable).")] = None,
        progress: Annotated[bool, typer.Option(help="Show the progress bar.")] = True,
    ) -> None:
        """Train DDPG (Paolo, Tai & Liu 2017), or the climb preset, and write logs and checkpoints."""
        from flipper_rl.training.trainer import train

        if out is None and resume is None:
            _fail("give --out DIR for a new run or --resume DIR to continue one")
        if out is not None and resume is not None and out.resolve() != resume.resolve():
            _fail("--out and --resume name different directories")
        if preset == "climb":
            _train_climb(net, total_steps, seed, env, set_ or [], out, resume)
            return
        try:
            cfg = build_train_config(preset, net, total_steps, seed, env, set_ or [], resume)
            summary = train(cfg, resume or out, resume=resume is not None, progress=progress)
        except (ValueError, CheckpointError, FileExistsError) as exc:
            _fail(str(exc))
        summary = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                   for k, v in summary.items() if k != "last_eval"}
        typer.echo(json.dumps(summary))  # strict JSON: no -Infinity without evaluations

    @app.command("plot")
    def plot_cmd(
        runs: Annotated[list[Path], typer.Argument(help="Run directories to compare.")],
        out: Annotated[Path, typer.Option(help="Output PNG.")],
    ) -> None:
        """Critic loss / Q value (paper figs 4-5), episode return and success per run."""
        from flipper_rl.training.plot import plot_runs

        try:
            typer.echo(str(plot_runs(runs, out)))
        except (FileNotFoundError, ValueError) as exc:
            _fail(str(exc))

    @bench_app.command("update")
    def bench_update_cmd(
        json_out: Annotated[bool, typer.Option("--json", help="Print JSON last.")] = False,
        repeats: Annotated[int, typer.Option(help="Interleaved rounds.")] = 12,
        block_updates: Annotated[int, typer.Option(help="Updates per timed block.")] = 15,
        threads: Annotated[int, typer.Option(help="Torch threads (0: default).")] = 0,
        bf16: Annotated[bool, typer.Option(help="Time our update under bf16 autocast.")] = False,
        sb3: Annotated[bool, typer.Option(help="Compare with Stable-Baselines3.")] = True,
        buffer_size: Annotated[int, typer.Option(hidden=True)] = 45000,
    ) -> None:
        """Gradient updates/s of our DDPG vs SB3 on flipper-shaped data (batch 64)."""
        from flipper_rl.training.bench_update import bench_update

        result = bench_update(repeats=repeats, block_updates=block_updates, threads=threads,
                              amp_bf16=bf16, include_sb3=sb3, buffer_size=buffer_size)
        if not json_out:
            for key, value in result.items():
                typer.echo(f"{key}: {value}")
        typer.echo(json.dumps(result) if json_out else "")
