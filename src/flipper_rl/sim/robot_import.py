"""A robot description from a URDF (or xacro) file and a map file: ``flipper-rl robots import``.

The URDF gives the masses (each link's mass goes to the part of its nearest mapped ancestor, a link
above or beside every mapped one to the chassis), the flipper joints' origins (the track axles: the
description's origin is their midpoint), limits, efforts and velocities, and the bounding boxes of the
links' geometry (:mod:`flipper_rl.sim.robot_urdf`). The map file (:mod:`flipper_rl.sim.robot_import_map`)
names the parts and states the rest. The result goes through the description's own checks and its
load-time settle (:func:`~flipper_rl.sim.robot_description.load_robot`); what the import assumed is
returned as notes, which :func:`imported_toml` writes into the robot file as comments.

By default the description couples the flippers into two pairs (front, rear), each moving as one: four
URDF flipper joints become two pairs, with one torque limit per pair (the sum of the pair's efforts). A map
with ``[flippers] topology = "four"`` keeps them apart: a servo per joint, its torque the weakest joint's
effort (:mod:`flipper_rl.sim.flipper_topology`).
"""

from __future__ import annotations

import hashlib
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flipper_rl.sim.robot_import_frame import ImportFrame, g
from flipper_rl.sim.robot_import_map import read_map
from flipper_rl.sim.robot_import_parts import (
    cameras_table,
    chassis_table,
    flippers_table,
    seat_table,
    servos_table,
    tracks_table,
)
from flipper_rl.sim.robot_schema import RobotDescription, from_dict
from flipper_rl.sim.robot_settle import check_integrable
from flipper_rl.sim.robot_text import to_toml
from flipper_rl.sim.robot_urdf import read_urdf


@dataclass(frozen=True)
class ImportedRobot:
    """An imported description and what the import assumed on the way (one line each)."""

    description: RobotDescription
    notes: tuple[str, ...]
    urdf_path: Path
    map_path: Path


def import_robot(urdf_path: Path, map_path: Path) -> ImportedRobot:
    """A settled description from a URDF or xacro file and its map file.

    Raises:
        ValueError: A bad map file, URDF, or a robot the description or its settle refuses; one line
            naming the file and the field.
    """
    robot_map = read_map(Path(map_path))
    tree = read_urdf(Path(urdf_path), robot_map.get("xacro", "args", {}), robot_map.packages(), robot_map.origin,
                     robot_map.get("xacro", "env", {}))
    try:
        imp = ImportFrame(tree, robot_map)
        groups = imp.groups()
        data = {"name": robot_map.name,
                "source": robot_map.source or f"imported from {Path(urdf_path).name} by flipper-rl robots import",
                "chassis": chassis_table(imp, groups), "tracks": tracks_table(imp, groups),
                "flippers": flippers_table(imp, groups), "servos": servos_table(imp), "cameras": cameras_table(imp),
                "seat": seat_table(imp, groups), "passenger": dict(robot_map.tables["passenger"])}
    except ValueError as exc:
        text = str(exc)
        raise ValueError(text if text.startswith(tree.origin) else f"{robot_map.origin}: {text}") from None
    origin = f"{robot_map.origin} with {tree.origin}"
    try:
        description = from_dict(data, origin=origin)
        check_integrable(description)  # the load-time settle, as load_robot gives a robot file
    except ValueError as exc:
        text = str(exc)
        raise ValueError(text if text.startswith(origin) else f"{origin}: {text}") from None
    pivot_y = np.mean([abs(imp.pose(j.child)[1, 3]) for js in imp.joints.values() for j in js])
    if abs(pivot_y - description.flipper_y_m) > 1e-9:
        imp.notes.append(f"flippers: the description puts them 5 mm outside the tracks, at y +-"
                         f"{g(description.flipper_y_m)} (the URDF's pivots are at +-{g(pivot_y)})")
    imp.notes.append("inertias: the description holds none (MuJoCo computes them from its boxes and cylinders); "
                     "the URDF's <inertia> and <inertial><origin> are not used")
    return ImportedRobot(description, tuple(imp.notes), Path(urdf_path), Path(map_path))


def imported_toml(robot: ImportedRobot) -> str:
    """The imported robot as a robot file, the import's sources and assumptions first, as comments."""
    digest = hashlib.sha256(robot.urdf_path.read_bytes()).hexdigest()[:12]
    head = [f"# Imported by `flipper-rl robots import {robot.urdf_path} --map {robot.map_path}`",
            f"# (that file's sha256 {digest}). Masses, flipper joint origins, limits, efforts and velocities are the",
            "# URDF's; the map file named the parts. Assumed or measured on the way:"]
    head += [f"#   - {note}" for note in robot.notes]
    # the source note again as a comment, wrapped: where the robot came from (its repository, commit and
    # licence, where the map says them) reads first, not only in the one long `source` line below
    head += [f"# {line}" for line in textwrap.wrap(f"Source: {robot.description.source}", 100)]
    return "\n".join(head) + "\n" + to_toml(robot.description)
