"""Command-line hook: ``robots``, the robot presets ``--robot`` accepts, ``--show`` of one robot's
complete description (every value, schema defaults included) as a robot file (a URDF or xacro file
with ``--map``: the robot file it imports to), and ``robots import``, that robot file written, with the
import's assumptions as comments (docs/robots.md).

Mount it with :func:`register`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from flipper_rl.cli.common import MapOpt, check_map_option, fail


def _list(as_json: bool, show: str | None, robot_map: str | None = None) -> None:
    """The presets, or ``show``'s whole description (``robot_map``: the map file of a URDF ``show``)."""
    from flipper_rl.sim.robot_description import load_robot, robot_presets
    from flipper_rl.sim.robot_text import to_toml

    if robot_map is not None and show is None:
        fail(f"--map {robot_map!r} goes with --show ROBOT.urdf (or .xacro, .urdf.xacro)")
    if show is not None:
        if as_json:
            fail("--show prints one robot as TOML; leave out --json")
        check_map_option(show, robot_map, "--show")
        try:
            desc = load_robot(show, robot_map)
        except ValueError as exc:
            fail(f"--show: {exc}")
        typer.echo(f"# {desc.name}: fingerprint {desc.fingerprint()}, {desc.total_mass_kg:g} kg with its "
                   f"passenger\n{to_toml(desc)}", nl=False)
        return
    presets = robot_presets()
    descs = {name: load_robot(name) for name in presets}
    width = max(len(name) for name in descs)
    for name, d in descs.items():
        lo, hi = d.passenger.range_kg
        cushion = f", cushion {d.seat.cushion_hz:g} Hz" if d.seat.cushion_hz > 0 else ""
        typer.echo(f"{name:<{width}} {d.total_mass_kg - d.passenger.mass_kg:6.1f} kg empty, passenger "
                   f"{lo:g}-{hi:g} kg, {d.width_m:.2f} m wide, seat {d.seat.mechanism}{cushion}  ({presets[name]})")
    if as_json:
        typer.echo(json.dumps({name: d.to_dict() for name, d in descs.items()}))


def register(app: typer.Typer) -> None:
    """Add ``robots`` (and ``robots import``) to ``app``."""
    robots_app = typer.Typer(invoke_without_command=True, no_args_is_help=False)

    @robots_app.callback()
    def robots(
        ctx: typer.Context,
        as_json: Annotated[bool, typer.Option("--json", help="Print every preset's description as JSON last.")
                           ] = False,
        show: Annotated[str | None, typer.Option(
            help="A preset, .toml file, or .urdf / .xacro file with --map: print its full resolved description, "
                 "every value, as a robot file (TOML; it loads back to the same robot).")] = None,
        robot_map: MapOpt = None,
    ) -> None:
        """List the robot presets --robot accepts (a .toml file of the same layout works too; `robots import`
        writes one from a URDF)."""
        if ctx.invoked_subcommand is None:
            _list(as_json, show, robot_map)
        elif as_json or show is not None or robot_map is not None:
            fail(f"--json, --show and --map belong to `robots` alone, not to `robots {ctx.invoked_subcommand}` "
                 "(whose own options go after its name)")

    @robots_app.command("import")
    def import_(
        urdf: Annotated[Path, typer.Argument(help="The robot's .urdf, or a .xacro file that expands to one.")],
        map_file: Annotated[Path, typer.Option("--map", help="The map file (TOML): which links and joints are "
                                                             "which part, and what the URDF cannot say.")],
        out: Annotated[Path, typer.Option(help="The robot file to write (.toml); --robot takes it.")],
        force: Annotated[bool, typer.Option(help="Overwrite --out if it exists.")] = False,
    ) -> None:
        """A robot file from a URDF or xacro file and a map file (docs/robots.md).

        Masses, flipper joint origins, limits, efforts and velocities come from the URDF; the result is
        checked and settled as any robot file, and what was assumed is written into it as comments.
        """
        from flipper_rl.sim.robot_import import import_robot, imported_toml

        if not out.name.endswith(".toml"):
            fail(f"--out={str(out)!r}; allowed: a .toml file (--robot loads robot files by that suffix)")
        if out.exists() and not force:
            fail(f"--out={str(out)!r} exists; allowed: a new file, or --force to overwrite it")
        try:
            robot = import_robot(urdf, map_file)
        except ValueError as exc:
            fail(str(exc))
        out.write_text(imported_toml(robot), encoding="utf-8")
        d = robot.description
        typer.echo(f"wrote {out}: {d.name}, fingerprint {d.fingerprint()}, {d.total_mass_kg:g} kg with its "
                   f"passenger, {len(robot.notes)} assumptions noted as comments")

    app.add_typer(robots_app, name="robots")
