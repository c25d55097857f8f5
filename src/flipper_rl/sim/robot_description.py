"""A robot a user can write: dimensions, masses, the passenger, servos and cameras as one TOML file.

A :class:`RobotDescription` is compiled to MJCF by :mod:`flipper_rl.sim.robot_mjcf`. The named presets
(:data:`ROBOTS`, TOML files in ``sim/robots/``) are the paper's chair (``b-free``, the robot every
published figure up to version 0.x used, with its 22 kg payload) and ``tracked-chair``, a powered
stair-climbing wheelchair in the size class of commercial tracked chairs with an adult passenger
and a pitching seat. ``flipper-rl robots`` lists them; ``--robot NAME|FILE`` picks one
(``--robot ROBOT.urdf --map MAP.toml`` a URDF).

Frame: x forward, z up, origin on the track axle line; all lengths in metres, masses in kilograms.
A file states every key (but for an optional feature's keys while the feature is off:
:data:`~flipper_rl.sim.robot_parts.FEATURES`); nothing is filled in from another robot. Every field is
range-checked, the parts are checked against each other (on the chassis, above the ground, the
passenger within its range) and :func:`load_robot` settles the robot on flat ground once
(:mod:`flipper_rl.sim.robot_settle`). A bad file is refused in one line naming it, the field and the
value; ``flipper-rl robots --show NAME`` prints a complete file. A URDF or xacro file loads with its
map file (``load_robot("x.urdf", "x.map.toml")``): imported (:mod:`flipper_rl.sim.robot_import`) as
``flipper-rl robots import`` does, then checked and settled as a robot file is.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from flipper_rl.sim.robot_parts import FEATURES, Cameras, Chassis, Flippers, Passenger, Seat, Servos, Tracks
from flipper_rl.sim.robot_schema import SECTIONS, RobotDescription, from_dict, read_toml
from flipper_rl.sim.robot_settle import check_integrable
from flipper_rl.validation import show

__all__ = ["DEFAULT_ROBOT", "FEATURES", "SECTIONS", "URDF_SUFFIXES", "Cameras", "Chassis", "Flippers", "Passenger",
           "RobotDescription", "Seat", "Servos", "Tracks", "from_dict", "is_urdf", "load_robot", "robot_presets"]
"""The parts, the schema and the loader: what the rest of the package imports robots from."""


def _preset_dir() -> Path:
    return Path(str(resources.files("flipper_rl").joinpath("sim/robots")))


def robot_presets() -> dict[str, Path]:
    """Every named robot and its TOML file."""
    return {p.stem: p for p in sorted(_preset_dir().glob("*.toml"))}


DEFAULT_ROBOT = "b-free"
"""The robot an env gets without ``robot=``: the paper's chair (every shipped controller's robot)."""


URDF_SUFFIXES = (".urdf", ".xacro")
"""What a ``robot`` path ends with to be imported through a map file (``.urdf.xacro`` ends with ``.xacro``)."""

_IMPORTED: dict[tuple, RobotDescription] = {}
"""(the URDF's and the map's path, size and mtime) -> its description: an env built again (a reset, each
evaluation's env, each vector env's copy) does not run xacro and the import again."""


def is_urdf(robot: object) -> bool:
    """Whether ``robot`` names a URDF or xacro file (which loads only with its map file)."""
    return isinstance(robot, (str, Path)) and str(robot).endswith(URDF_SUFFIXES)


def load_robot(robot: str | Path | RobotDescription | None = None,
               robot_map: str | Path | None = None) -> RobotDescription:
    """A description from a preset name, a TOML file path, a URDF or xacro path with its map file
    ``robot_map``, or a description (returned as is), each settled once on flat ground
    (:func:`~flipper_rl.sim.robot_settle.check_integrable`).

    Raises:
        ValueError: An unknown name (listing the presets), an unreadable, non-UTF-8 or invalid file
            (naming it), a ``robot_map`` without a URDF ``robot`` or a URDF without one, a map or URDF
            the import refuses (naming the file and the field), or a robot the physics step cannot
            integrate (naming the file, if any, and the servo gains).
    """
    if robot_map is not None or is_urdf(robot):
        return _imported(robot, robot_map)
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
        raise ValueError(f"robot={show(robot)}; allowed: {', '.join(presets)}, a .toml file, or a .urdf / .xacro "
                         "file with robot_map")
    origin = f"robot file {str(path)!r}"
    data = read_toml(path, origin)
    return _integrable(from_dict(data, origin=origin), origin)


def _imported(robot: object, robot_map: object) -> RobotDescription:
    """The description a URDF or xacro ``robot`` imports to with ``robot_map`` (cached by the files' sizes
    and mtimes: an edited URDF or map imports anew; a file a xacro includes is not watched)."""
    if not is_urdf(robot):
        raise ValueError(f"robot_map={show(robot_map)} given without a URDF robot (robot={show(robot)}); allowed: "
                         "robot_map with a robot ending in .urdf, .xacro or .urdf.xacro")
    if robot_map is None:
        raise ValueError(f"robot={show(robot)} needs robot_map=MAP.toml: a URDF or xacro robot loads with its "
                         "map file, which names its parts (docs/robots.md)")
    if not isinstance(robot_map, (str, Path)):
        raise ValueError(f"robot_map={show(robot_map)}; allowed: the path of a map file (TOML)")
    for name, path in (("robot", robot), ("robot_map", robot_map)):  # named by its keyword: the import names files only
        if not Path(path).is_file():
            raise ValueError(f"{name}={show(path)}: no such file")
    from flipper_rl.sim.robot_import import import_robot  # imports this module: here, not at the top

    key = (_stamp(robot), _stamp(robot_map))
    if key not in _IMPORTED:
        # import_robot builds the same table a robot file holds and passes it through from_dict and the
        # load-time settle (_integrable): the checks a .toml of the same robot gets
        _IMPORTED[key] = import_robot(Path(robot), Path(robot_map)).description
    return _IMPORTED[key]


def _stamp(path: str | Path) -> tuple:
    """``path`` resolved, with its size and mtime (None for a file that cannot be read: the import names it)."""
    try:
        stat = Path(path).stat()
    except OSError:
        return str(path), None, None
    return str(Path(path).resolve()), stat.st_size, stat.st_mtime_ns


def _integrable(desc: RobotDescription, origin: str | None = None) -> RobotDescription:
    """``desc`` once the physics step has integrated it (:func:`~flipper_rl.sim.robot_settle.check_integrable`,
    cached)."""
    try:
        check_integrable(desc)
    except ValueError as exc:
        raise ValueError(f"{origin}: {exc}" if origin else str(exc)) from None
    return desc
