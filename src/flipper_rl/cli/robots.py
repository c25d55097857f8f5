"""Command-line hook: ``robots``, the robot presets ``--robot`` accepts, and ``--show`` of one robot's
complete description (every value, schema defaults included) as a robot file.

Mount it with :func:`register`.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from flipper_rl.cli.common import fail


def register(app: typer.Typer) -> None:
    """Add ``robots`` to ``app``."""

    @app.command()
    def robots(
        as_json: Annotated[bool, typer.Option("--json", help="Print every preset's description as JSON last.")
                           ] = False,
        show: Annotated[str | None, typer.Option(
            help="A preset or .toml file: print its full resolved description, every value, as a robot file "
                 "(TOML; it loads back to the same robot).")] = None,
    ) -> None:
        """List the robot presets --robot accepts (a .toml file of the same layout works too)."""
        from flipper_rl.sim.robot_description import load_robot, robot_presets
        from flipper_rl.sim.robot_text import to_toml

        if show is not None:
            if as_json:
                fail("--show prints one robot as TOML; leave out --json")
            try:
                desc = load_robot(show)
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
