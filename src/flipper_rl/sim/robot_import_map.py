"""The map file of a robot import (:mod:`flipper_rl.sim.robot_import`): what a URDF cannot say about a
robot in this project's terms, as TOML. docs/robots.md describes it field by field.

It names the URDF's parts (the chassis link, the two track links, the front and rear flipper joints,
the camera, IMU and seat links) and states what a URDF has no element for (servo gains, the camera's
field of view, the flipper tip pulley, the joint angle at which the flippers lie flat, the passenger).
A robot whose tracks are its flippers names no track links: the description's main tracks are then an
approximation built from the flippers (:func:`~flipper_rl.sim.robot_import_parts.tracks_table`).
Geometry it states wins over the bounding boxes the import would measure; masses, joint origins,
limits, efforts and velocities always come from the URDF (but for the approximated main tracks' mass,
which the map states and the chassis gives up). Every error is one line naming the map file, the field,
the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flipper_rl.sim.robot_parts import Passenger, Seat
from flipper_rl.sim.robot_schema import read_toml
from flipper_rl.validation import show

SEAT_FROM_LINK = ("x_m", "z_m", "mass_kg")
"""The [seat] fields that come from the URDF when the map names the seat's link."""
FROM_LINK: tuple[tuple[str, str, tuple[str, ...], tuple[str, ...]], ...] = (
    ("seat", "link", SEAT_FROM_LINK, ()),
    ("cameras", "front_link", ("x_m", "z_m"), ("tilt_deg",)),
    ("cameras", "imu_link", ("imu_z_m",), ()),
    ("tracks", "links", ("mass_kg",), ()),
)
"""Values a link's pose gives, or the map states: (table, link key, the values it gives, and those it
may measure but a map without the link must state too). A map gives the link or the values, not both.
[tracks] without links: the robot's tracks are its flippers, and the map states the mass the
description's approximated main tracks take out of the chassis's."""
TABLES: dict[str, dict[str, str]] = {
    "xacro": {"args": "table of text", "env": "table of text"},
    "packages": {},
    "chassis": {"link": "link", "length_m": "number", "width_m": "number", "height_m": "number", "z_m": "number"},
    "tracks": {"links": "links", "pulley_radius_m": "number", "width_m": "number", "gauge_m": "number",
               "mass_kg": "number"},
    "flippers": {"front": "joints", "rear": "joints", "tip_radius_m": "number", "length_m": "number",
                 "width_m": "number", "flat_angle_rad": "angle or pair", "topology": "any"},
    "servos": {"kp_nm_per_rad": "number", "armature": "number"},
    "cameras": {"front_link": "link", "rear_link": "link", "imu_link": "link", "fovy_deg": "number",
                "tilt_deg": "number", "x_m": "number", "z_m": "number", "imu_z_m": "number"},
    "seat": {"link": "link", **{f: "any" for f in Seat.__dataclass_fields__}},
    "passenger": {f: "any" for f in Passenger.__dataclass_fields__},
}
"""Each table of a map file, its keys and what each holds ('links'/'joints': two names, left then right;
'angle or pair': one number for both flipper pairs, or [FRONT, REAR]; [packages] holds any names, each a
folder)."""
REQUIRED: dict[str, tuple[str, ...]] = {
    "chassis": ("link",), "tracks": (), "flippers": ("front", "rear", "tip_radius_m"),
    "servos": ("kp_nm_per_rad", "armature"), "cameras": ("fovy_deg",),
    "seat": ("mechanism",), "passenger": tuple(Passenger.__dataclass_fields__),
}
"""The keys a map file must state (a table listed here is required)."""


@dataclass(frozen=True)
class RobotMap:
    """A read map file: its tables as given (checked for keys and kinds), and where it is.

    Attributes:
        path: The map file. origin: ``map file 'path'``, the prefix of its errors.
        name: The robot's name. source: Its source note ('' when the map gives none).
        tables: Each table of :data:`TABLES` the file has, as plain data.
    """

    path: Path
    origin: str
    name: str
    source: str
    tables: dict[str, dict[str, Any]]

    def get(self, table: str, key: str, default: Any = None) -> Any:
        """``[table] key``, or ``default`` where the file leaves it out."""
        return self.tables.get(table, {}).get(key, default)

    def flat_angles_rad(self) -> dict[str, float]:
        """``[flippers] flat_angle_rad`` per pair (``front``, ``rear``): the URDF joint angle at which the
        pair lies flat, the description's 0 (0 where the map states none)."""
        given = self.get("flippers", "flat_angle_rad", 0.0)
        front, rear = given if isinstance(given, list) else (given, given)
        return {"front": float(front), "rear": float(rear)}

    def packages(self) -> dict[str, Path]:
        """``[packages]``: the folder each ROS package name stands for (``package://NAME`` in mesh URIs,
        ``$(find NAME)`` in xacro), relative to the map file's own."""
        return {name: self.path.parent / folder for name, folder in self.tables.get("packages", {}).items()}


def _finite(value: Any) -> bool:
    """A TOML number that is not a boolean, infinity or nan."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_value(origin: str, table: str, key: str, value: Any) -> None:
    kind, where = TABLES[table][key], f"{origin}: [{table}] {key}={show(value)}"
    if kind in ("link", ) and not (isinstance(value, str) and value):
        raise ValueError(f"{where} is not a link name; allowed: the name of a <link> of the URDF")
    if kind in ("links", "joints") and not (isinstance(value, list) and len(value) == 2
                                          and all(isinstance(v, str) and v for v in value)):
        raise ValueError(f"{where} is not two {kind[:-1]} names; allowed: [\"LEFT\", \"RIGHT\"], "
                         f"<{kind[:-1]}> names of the URDF")
    if kind == "number" and not _finite(value):
        raise ValueError(f"{where} is not a number; allowed: a finite number (the description checks its range)")
    if kind == "angle or pair" and not (_finite(value) or (isinstance(value, list) and len(value) == 2
                                                           and all(_finite(v) for v in value))):
        raise ValueError(f"{where} is not an angle or two; allowed: a finite number of radians (both pairs) or "
                         "[FRONT, REAR]")
    if kind == "table of text" and not (isinstance(value, dict) and all(isinstance(v, str) for v in value.values())):
        raise ValueError(f"{where} is not a table of text; allowed: {{ NAME = \"TEXT\", ... }}")


def read_map(path: Path) -> RobotMap:
    """Read and check a map file's layout (the values' ranges are the description's to check).

    Raises:
        ValueError: An unreadable or invalid TOML file, an unknown or missing table or key, a value of
            the wrong kind, or [seat] fields given beside its link; each naming the file and the field.
    """
    path = Path(path)
    origin = f"map file {str(path)!r}"
    data = read_toml(path, origin)
    allowed = ("name", "source", *TABLES)
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise ValueError(f"{origin}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(allowed)}")
    name, source = data.get("name"), data.get("source", "")
    if not isinstance(name, str) or not name:
        raise ValueError(f"{origin}: name={show(name)}; allowed: non-empty text (the imported robot's name)")
    if not isinstance(source, str):
        raise ValueError(f"{origin}: source={show(source)}; allowed: text")
    missing = [t for t in REQUIRED if t not in data]
    if missing:
        raise ValueError(f"{origin}: missing table(s) {', '.join(f'[{t}]' for t in missing)}; required: "
                         f"{', '.join(f'[{t}]' for t in REQUIRED)}")
    tables = {}
    for table, keys in TABLES.items():
        if table not in data:
            continue
        given = data[table]
        if not isinstance(given, dict):
            raise ValueError(f"{origin}: [{table}] must be a table, got {show(given)}")
        if table == "packages":
            bad = [k for k, v in given.items() if not isinstance(v, str)]
            if bad:
                raise ValueError(f"{origin}: [packages] {bad[0]}={show(given[bad[0]])}; allowed: a folder (text, "
                                 "relative to the map file)")
            tables[table] = dict(given)
            continue
        bad = [k for k in given if k not in keys]
        if bad:
            raise ValueError(f"{origin}: [{table}] has unknown key(s) {', '.join(map(repr, bad))}; allowed: "
                             f"{', '.join(keys)}")
        absent = [k for k in REQUIRED.get(table, ()) if k not in given]
        if absent:
            raise ValueError(f"{origin}: [{table}] is missing {', '.join(absent)}; required: "
                             f"{', '.join(REQUIRED[table])}")
        for key, value in given.items():
            _check_value(origin, table, key, value)
        tables[table] = dict(given)
    for table, link, gives, measures in FROM_LINK:
        given = tables[table]
        if link in given:
            doubled = [k for k in gives if k in given]
            if doubled:
                raise ValueError(f"{origin}: [{table}] gives {', '.join(doubled)} beside {link}={given[link]!r}; "
                                 f"allowed: either the link (the URDF then gives them) or {', '.join(gives)}")
        else:
            absent = [k for k in (*gives, *measures) if k not in given]
            if absent:
                raise ValueError(f"{origin}: [{table}] has no {link} and no {', '.join(absent)}; allowed: "
                                 f"{link} (the URDF then gives {', '.join(gives)}) or the values "
                                 f"{', '.join((*gives, *measures))}")
    return RobotMap(path, origin, name, source, tables)
