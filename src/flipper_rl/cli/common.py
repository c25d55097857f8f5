"""What every ``flipper-rl`` command shares: one way to refuse bad input, the robot options."""

from __future__ import annotations

from typing import Annotated, NoReturn

import typer


def fail(message: str) -> NoReturn:
    """Print ``error: message`` on stderr and exit with status 2 (a usage error, as typer's own)."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(2)


RobotOpt = Annotated[str | None, typer.Option(help="Robot preset, .toml file, or .urdf / .xacro file with --map "
                                                   "(flipper-rl robots; default b-free).")]
MapOpt = Annotated[str | None, typer.Option("--map", help="The map file (TOML) of a .urdf / .xacro --robot: which "
                                                          "links are which part (docs/robots.md).")]


def check_map_option(robot: str | None, robot_map: str | None, option: str = "--robot") -> None:
    """Refuse ``--map`` without a URDF robot and a URDF robot without ``--map``, in one line each
    (``option``: the option that names the robot)."""
    from flipper_rl.sim.robot_description import is_urdf

    if robot_map is not None and not is_urdf(robot):
        fail(f"--map {robot_map!r} applies to a URDF robot only; give {option} ROBOT.urdf (or .xacro, .urdf.xacro)"
             + ("" if robot is None else f", not {option} {robot!r}"))
    if robot_map is None and is_urdf(robot):
        fail(f"{option} {robot!r} needs --map MAP.toml: the map file that names its parts (docs/robots.md)")


def robot_kwargs(robot, passenger_kg, passenger_com_m, randomization, robot_map=None) -> dict:
    """Env kwargs of the robot options (checked here, so that a bad one is one clear line)."""
    from flipper_rl.envs.options import check_robot

    kwargs = {k: v for k, v in (("robot", robot), ("robot_map", robot_map), ("passenger_kg", passenger_kg),
                                ("passenger_com_above_seat_m", passenger_com_m),
                                ("randomization", randomization)) if v is not None}
    check_map_option(robot, robot_map)
    if robot is not None:
        try:
            check_robot(robot, robot_map)
        except ValueError as exc:
            fail(f"--robot: {exc}")
    return kwargs
