"""A robot a user can write: dimensions, masses, the passenger, servos and cameras as one TOML file.

A :class:`RobotDescription` is compiled to MJCF by :mod:`flipper_rl.sim.robot_mjcf`. The named presets
(:data:`ROBOTS`, TOML files in ``sim/robots/``) are the paper's chair (``b-free``, the robot every
published figure up to version 0.x used, with its 22 kg payload) and ``tracked-chair``, a powered
stair-climbing wheelchair in the size class of commercial tracked chairs with an adult passenger
and a pitching seat. ``flipper-rl robots`` lists them; ``--robot NAME|FILE`` picks one.

Frame: x forward, z up, origin on the track axle line; all lengths in metres, masses in kilograms.
A file states every key (but for an optional feature's keys while the feature is off:
:data:`~flipper_rl.sim.robot_parts.FEATURES`); nothing is filled in from another robot. Every field is
range-checked, the parts are checked against each other (on the chassis, above the ground, the
passenger within its range) and :func:`load_robot` settles the robot on flat ground once
(:mod:`flipper_rl.sim.robot_settle`). A bad file is refused in one line naming it, the field and the
value; ``flipper-rl robots --show NAME`` prints a complete file.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from flipper_rl.sim.robot_parts import FEATURES, Cameras, Chassis, Flippers, Passenger, Seat, Servos, Tracks
from flipper_rl.sim.robot_schema import SECTIONS, RobotDescription, from_dict, read_toml
from flipper_rl.sim.robot_settle import check_integrable
from flipper_rl.validation import show

__all__ = ["DEFAULT_ROBOT", "FEATURES", "SECTIONS", "Cameras", "Chassis", "Flippers", "Passenger", "RobotDescription",
           "Seat", "Servos", "Tracks", "from_dict", "load_robot", "robot_presets"]
"""The parts, the schema and the loader: what the rest of the package imports robots from."""


def _preset_dir() -> Path:
    return Path(str(resources.files("flipper_rl").joinpath("sim/robots")))


def robot_presets() -> dict[str, Path]:
    """Every named robot and its TOML file."""
    return {p.stem: p for p in sorted(_preset_dir().glob("*.toml"))}


DEFAULT_ROBOT = "b-free"
"""The robot an env gets without ``robot=``: the paper's chair (every shipped controller's robot)."""


def load_robot(robot: str | Path | RobotDescription | None = None) -> RobotDescription:
    """A description from a preset name, a TOML file path, or a description (returned as is), each
    settled once on flat ground (:func:`~flipper_rl.sim.robot_settle.check_integrable`).

    Raises:
        ValueError: An unknown name (listing the presets), an unreadable, non-UTF-8 or invalid file
            (naming it), or a robot the physics step cannot integrate (naming the file, if any, and the
            servo gains).
    """
    if robot is None:
        robot = DEFAULT_ROBOT
    if isinstance(robot, RobotDescription):
        return _integrable(robot)
    presets = robot_presets()
    if isinstance(robot, str) and robot in presets:
        path = presets[robot]
    elif isinstance(robot, (str, Path)) and str(robot).endswith(".toml"):
        path = Path(robot)
    else:
        raise ValueError(f"robot={show(robot)}; allowed: {', '.join(presets)} or a .toml file")
    origin = f"robot file {str(path)!r}"
    data = read_toml(path, origin)
    return _integrable(from_dict(data, origin=origin), origin)


def _integrable(desc: RobotDescription, origin: str | None = None) -> RobotDescription:
    """``desc`` once the physics step has integrated it (:func:`~flipper_rl.sim.robot_settle.check_integrable`,
    cached)."""
    try:
        check_integrable(desc)
    except ValueError as exc:
        raise ValueError(f"{origin}: {exc}" if origin else str(exc)) from None
    return desc
