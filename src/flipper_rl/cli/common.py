"""What every ``flipper-rl`` command shares: one way to refuse bad input, the robot options."""

from __future__ import annotations

from typing import Annotated, NoReturn

import typer


def fail(message: str) -> NoReturn:
    """Print ``error: message`` on stderr and exit with status 2 (a usage error, as typer's own)."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(2)


RobotOpt = Annotated[str | None, typer.Option(help="Robot preset or .toml file (flipper-rl robots; default "
                                                   "b-free).")]


def robot_kwargs(robot, passenger_kg, passenger_com_m, randomization) -> dict:
    """Env kwargs of the robot options (checked here, so that a bad one is one clear line)."""
    from flipper_rl.envs.options import check_robot

    kwargs = {k: v for k, v in (("robot", robot), ("passenger_kg", passenger_kg),
                                ("passenger_com_above_seat_m", passenger_com_m),
                                ("randomization", randomization)) if v is not None}
    if robot is not None:
        try:
            check_robot(robot)
        except ValueError as exc:
            fail(f"--robot: {exc}")
    return kwargs
