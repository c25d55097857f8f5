"""Command-line hooks: ``train``, ``plot``, ``curves``, ``sweep``, ``report`` and ``bench update``.

Mount them on the project's CLI with :func:`register`::

    app = typer.Typer(); bench_app = typer.Typer(); app.add_typer(bench_app, name="bench")
    register(app, bench_app)

Each command imports what it runs (torch, MuJoCo, Ray, matplotlib) when it runs, so that
``flipper-rl --help`` and every ``--help`` stay fast.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from flipper_rl.agents.registry import ALGORITHMS
from flipper_rl.cli.common import MapOpt, fail, robot_kwargs
from flipper_rl.training.presets import PRESETS

if TYPE_CHECKING:
    from flipper_rl.training.config import RunConfig


def build_train_config(preset: str | None, algo: str | None, net: str | None, total_steps: int | None,
                       seed: int | None, env: str | None, sets: list[str], resume: Path | None) -> RunConfig:
    """The config a ``train`` invocation asks for (a resumed run starts from its own config.json).

    Raises:
        ValueError: Bad preset, algorithm, field or value; a resume dir without config.json.
    """
    from flipper_rl.storage import CONFIG
    from flipper_rl.training.config import RunConfig, make_config
    from flipper_rl.training.overrides import apply_sets, replace_fields

    direct = {k: v for k, v in (("net", net), ("total_steps", total_steps), ("seed", seed),
                                ("env_id", env)) if v is not None}
    if resume is None:
        return make_config(preset, algo, overrides=direct, sets=sets)
    if preset is not None or algo is not None:
        raise ValueError("--preset / --algo do not apply to --resume: the run's config.json says what it is")
    path = resume / CONFIG
    if not path.is_file():
        raise ValueError(f"cannot resume {resume}: no {CONFIG} there")
    try:
        saved = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"cannot resume {resume}: {CONFIG} is not valid JSON ({exc})") from None
    return apply_sets(replace_fields(RunConfig.from_json(saved), direct), sets)


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add ``train`` and ``plot`` to ``app`` and ``update`` to ``bench_app``."""

    @app.command("train")
    def train_cmd(
        preset: Annotated[str | None, typer.Option(
            help=f"Config preset: {', '.join(f'{k} ({v[0]})' for k, v in PRESETS.items())}. "
                 "Default: fast, unless --algo is given.")] = None,
        algo: Annotated[str | None, typer.Option(
            help=f"Algorithm, with its default config: {', '.join(ALGORITHMS)}.")] = None,
        net: Annotated[str | None, typer.Option(help="Conv branches: 2d or 3d.")] = None,
        total_steps: Annotated[int | None, typer.Option(help="Env steps to train for.")] = None,
        seed: Annotated[int | None, typer.Option(help="Seed of every random draw.")] = None,
        out: Annotated[Path | None, typer.Option(help="New run directory (runs/NAME).")] = None,
        resume: Annotated[Path | None, typer.Option(help="Continue the run in this dir.")] = None,
        env: Annotated[str | None, typer.Option(help="Gymnasium id (default: stairs).")] = None,
        set_: Annotated[list[str] | None,
                        typer.Option("--set", help="Override name=value (repeatable; any config field).")] = None,
        progress: Annotated[bool, typer.Option(help="Show the progress bar.")] = True,
        robot: Annotated[str | None, typer.Option(help="Robot preset name, .toml file, or .urdf / .xacro file with "
                                                       "--map (flipper-rl robots); recorded in the run's env_kwargs.")
                         ] = None,
        robot_map: MapOpt = None,
    ) -> None:
        """Train an agent (DDPG as in Paolo, Tai & Liu 2017; DAgger with --preset climb; ...)."""
        from flipper_rl.storage import CheckpointError, StorageError
        from flipper_rl.training.run import train

        if out is None and resume is None:
            fail("give --out DIR for a new run or --resume DIR to continue one")
        if out is not None and resume is not None and out.resolve() != resume.resolve():
            fail("--out and --resume name different directories")
        # a bad --robot or --map is one line, before anything is written
        robot_env = (robot_kwargs(robot, None, None, None, robot_map)
                     if robot is not None or robot_map is not None else None)
        try:
            cfg = build_train_config(preset, algo, net, total_steps, seed, env, set_ or [], resume)
            if robot_env is not None:
                from flipper_rl.training.overrides import replace_fields

                # both recorded, so a resumed run and its evaluations build the same robot; a map left
                # from the run's earlier robot goes with it
                kept = {k: v for k, v in cfg.env.env_kwargs.items() if k != "robot_map"}
                cfg = replace_fields(cfg, {"env_kwargs": {**kept, **robot_env}})
            summary = train(cfg, resume or out, resume=resume is not None, progress=progress)
        except (ValueError, CheckpointError, FileExistsError, StorageError) as exc:
            fail(str(exc))
        typer.echo(summary.pop("note"), err=True)
        summary["last_eval"] = None if summary["last_eval"] is None else {
            k: v for k, v in summary["last_eval"].items() if k in ("success_rate", "flip_rate", "mean_return")}
        typer.echo(json.dumps(summary))

    @app.command("plot")
    def plot_cmd(
        runs: Annotated[list[Path], typer.Argument(help="Run directories to compare (name_s0, name_s1, ... "
                                                    "form one band).")],
        out: Annotated[Path, typer.Option(help="Output PNG.")],
    ) -> None:
        """Critic loss / Q value (paper figs 4-5), episode return and success per run, seeds as mean and band."""
        from flipper_rl.experiments.plot import plot_runs
        from flipper_rl.storage import StorageError

        try:
            typer.echo(str(plot_runs(runs, out)))
        except (FileNotFoundError, ValueError, StorageError) as exc:
            fail(str(exc))

    @app.command("curves")
    def curves_cmd(
        runs: Annotated[list[Path], typer.Argument(help="Run directories (name_s0, name_s1, ... form one band).")],
        out: Annotated[Path, typer.Option(help="Output PNG.")],
        metric: Annotated[list[str] | None, typer.Option(help="eval/* metric (repeatable).")] = None,
    ) -> None:
        """Learning curves: evaluation metrics against env steps and wall-clock, seeds as mean and band."""
        from flipper_rl.experiments.curves import plot_curves
        from flipper_rl.storage import StorageError

        try:
            typer.echo(str(plot_curves(runs, out, metric or ("eval/success_rate", "eval/return"))))
        except (FileNotFoundError, ValueError, StorageError) as exc:
            fail(str(exc))

    @app.command("sweep")
    def sweep_cmd(
        spec: Annotated[Path, typer.Argument(help="Sweep spec (TOML): [sweep] settings and [[runs]].")],
        out: Annotated[Path, typer.Option(help="Sweep directory (one run directory per run).")],
        address: Annotated[str | None, typer.Option(help="Ray cluster address (default: a local Ray).")] = None,
        progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
    ) -> None:
        """Run a grid of training runs as Ray tasks; restarted, it skips done runs and resumes the rest."""
        from flipper_rl.experiments.sweep import run_sweep
        from flipper_rl.experiments.sweep_spec import load_sweep
        from flipper_rl.storage import StorageError

        try:
            sweep = load_sweep(spec, out)
        except (FileNotFoundError, ValueError) as exc:
            fail(str(exc))
        try:
            statuses = run_sweep(sweep, address, progress)
        except (ValueError, StorageError) as exc:  # e.g. a run asking more CPUs than a local Ray has
            fail(str(exc))
        for status in statuses:
            typer.echo(f"{status['run']}: {status['status']}")
        failed = [s["run"] for s in statuses if s["status"].startswith("failed")]
        if failed:
            fail(f"{len(failed)} run(s) failed: {', '.join(failed)}; the same command retries them")

    @app.command("report")
    def report_cmd(
        sweep_dir: Annotated[Path, typer.Argument(help="A sweep directory (finished or not).")],
        out: Annotated[Path | None, typer.Option(help="Also write the Markdown table here.")] = None,
        figure: Annotated[Path | None, typer.Option(help="Learning-curve figure (PNG).")] = None,
    ) -> None:
        """A sweep's Markdown table (final evaluations, steps and wall-clock to 0.95) and its curves."""
        from flipper_rl.experiments.report import report
        from flipper_rl.storage import StorageError, write_text

        try:
            table = report(sweep_dir, figure)
            if out is not None:
                write_text(out, table + "\n", "table")
        except (FileNotFoundError, ValueError, StorageError) as exc:
            fail(str(exc))
        typer.echo(table)

    @bench_app.command("update")
    def bench_update_cmd(
        json_out: Annotated[bool, typer.Option("--json", help="Print JSON last.")] = False,
        repeats: Annotated[int, typer.Option(help="Interleaved rounds.")] = 12,
        block_updates: Annotated[int, typer.Option(help="Updates per timed block.")] = 15,
        threads: Annotated[int, typer.Option(help="Torch threads (0: default).")] = 0,
        bf16: Annotated[bool, typer.Option(help="Time ours under bf16 autocast (fast only with native bf16).")] = False,
        sb3: Annotated[bool, typer.Option(help="Compare with Stable-Baselines3.")] = True,
        buffer_size: Annotated[int, typer.Option(hidden=True)] = 45000,
        algo: Annotated[str, typer.Option(help="ddpg, td3 or sac (against SB3's same algorithm).")] = "ddpg",
        shared_twin_encoder: Annotated[bool, typer.Option(
            help="TD3/SAC: our twin critics share one encoder, as SB3's do (--no-...: one each).")] = True,
    ) -> None:
        """Gradient updates/s of our DDPG / TD3 / SAC vs SB3's on flipper-shaped data (batch 64)."""
        from flipper_rl.bench.update import bench_update

        try:
            result = bench_update(repeats=repeats, block_updates=block_updates, threads=threads,
                                  amp_bf16=bf16, include_sb3=sb3, buffer_size=buffer_size, algo=algo,
                                  shared_twin_encoder=shared_twin_encoder)
        except ValueError as exc:
            fail(str(exc))
        if not json_out:
            for key, value in result.items():
                typer.echo(f"{key}: {value}")
        typer.echo(json.dumps(result) if json_out else "")
