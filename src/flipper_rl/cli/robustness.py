"""Command-line hook: ``robustness``, a matrix of controllers x conditions on paired seeds.

Mount it with :func:`register`. The command imports what it runs (MuJoCo, torch, matplotlib) when it
runs, so that ``flipper-rl --help`` stays fast.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from flipper_rl.cli.common import MapOpt, fail, robot_kwargs


def register(app: typer.Typer) -> None:
    """Add ``robustness`` to ``app``."""

    @app.command("robustness")
    def robustness_cmd(
        matrix: Annotated[str, typer.Option(
            help="A named matrix (belt-speed, ...: an unknown name lists them) or a .json / .toml file of "
                 "cells, each with name, terrain, env_kwargs and label.")] = "belt-speed",
        controllers: Annotated[str, typer.Option(
            help="Comma-separated controllers: scripted, flat, pretrained, pretrained-multi, run "
                 "directories, checkpoint files or exported policy directories (flipper-rl export; DIR+native: "
                 "through the runtime on the robot's own 424 x 240 images); NAME+guard, NAME+edge: behind the "
                 "tip-over guard, the edge governor.")] = "scripted",
        episodes: Annotated[int, typer.Option(help="Episodes per (controller, cell), on the same seeds.")] = 200,
        seed: Annotated[int, typer.Option(help="Seed of the first episode (episode i uses seed + i).")] = 0,
        out: Annotated[Path | None, typer.Option(
            help="Output folder (default runs/robustness/MATRIX; not a run's or a sweep's directory); rerun "
                 "with the same arguments to resume.")] = None,
        workers: Annotated[int, typer.Option(help="Chunks at once, as Ray tasks (1 without --address: in this "
                                                  "process).")] = 2,
        address: Annotated[str | None, typer.Option(
            help="A Ray cluster to run the chunks on (ray://HOST:PORT or HOST:PORT); default a local Ray.")] = None,
        chunk: Annotated[int, typer.Option(help="Episodes per chunk (the unit saved and resumed).")] = 10,
        progress: Annotated[bool, typer.Option(help="Show the progress bar.")] = True,
        as_json: Annotated[bool, typer.Option("--json", help="Print matrix.json as the last line.")] = False,
        allow_robot_mismatch: Annotated[bool, typer.Option(
            "--allow-robot-mismatch", help="Run learned policies on another robot than they were trained on.")
        ] = False,
        robot: Annotated[str | None, typer.Option(
            help="Put every cell on this robot instead of its own (a preset, .toml, or .urdf / .xacro with --map): "
                 "the matrix's conditions on another machine, e.g. a variant whose cameras differ.")] = None,
        robot_map: MapOpt = None,
    ) -> None:
        """Success and flip rates (Wilson 95 % intervals) of controllers across conditions."""
        from flipper_rl.experiments.robustness import on_robot, resolve_matrix, run_matrix
        from flipper_rl.experiments.robustness_report import markdown
        from flipper_rl.storage import RunDirError, StorageError
        from flipper_rl.training.rundir import refuse_run_dirs

        try:
            name, cells = resolve_matrix(matrix)
        except ValueError as exc:
            fail(f"--matrix: {exc}")
        if robot is not None or robot_map is not None:
            cells = on_robot(cells, robot_kwargs(robot, None, None, None, robot_map))
        names = [c.strip() for c in controllers.split(",") if c.strip()]
        if not names:
            fail(f"--controllers {controllers!r} names no controller; give comma-separated names "
                 "(scripted, flat, pretrained, ...)")
        out_dir = out if out is not None else Path("runs") / "robustness" / name
        try:
            refuse_run_dirs(out_dir)
        except RunDirError as exc:
            fail(f"--out: {exc}")
        try:
            report = run_matrix(cells, names, episodes, seed, out_dir, workers=workers, chunk=chunk,
                                progress=progress, allow_robot_mismatch=allow_robot_mismatch, address=address)
        except (ValueError, StorageError) as exc:
            fail(str(exc))
        typer.echo(markdown(report))
        typer.echo(f"wrote {out_dir / 'matrix.json'}, matrix.md and matrix.png")
        if as_json:
            typer.echo(json.dumps(report))
