"""The frame and the masses of a robot import (:mod:`flipper_rl.sim.robot_import`): the mapped parts
looked up in the URDF tree, the description's frame (the midpoint of the flipper axles, the chassis
link's axes), every link's pose in it (and a flipper's at the joint angle where it lies flat), each
link's part, and the notes the import gathers.
"""

from __future__ import annotations

import math

import numpy as np

from flipper_rl.sim.robot_import_map import RobotMap
from flipper_rl.sim.robot_urdf import UrdfTree

AXLE_TOLERANCE_M = 1e-3
"""How far (m) the four flipper pivots may be off two common axles (left and right at one x and z, front
and rear at one z): the description puts each pair on one through-axle."""
GEOMETRY_DECIMALS = 9
"""Measured lengths are rounded to a nanometre: the poses' floating-point residue (0.07999999999999999)
means nothing and would only clutter the robot file."""


def g(x: float) -> str:
    """A number for a note or an error (6 significant digits)."""
    return f"{x + 0.0:.6g}"  # + 0.0: a -0.0 reads as 0


def vec(v) -> str:
    """A vector for a note or an error: ``(x, y, z)``."""
    return "(" + ", ".join(g(float(x)) for x in v) + ")"


class ImportFrame:
    """One import: the mapped links and joints (each looked up, so that a wrong name fails first), the
    description's frame, and the notes the import gathers (``notes``, one line each)."""

    def __init__(self, tree: UrdfTree, robot_map: RobotMap):
        self.tree, self.map, self.notes = tree, robot_map, []
        m = robot_map
        self.chassis = m.get("chassis", "link")
        tree.link(self.chassis, "[chassis] link")
        self.tracks: list[str] | None = m.get("tracks", "links")  # None: the robot's tracks are its flippers
        for name in self.tracks or ():
            tree.link(name, "[tracks] links")
        self.joints = {end: [tree.joint(j, f"[flippers] {end}") for j in m.get("flippers", end)]
                       for end in ("front", "rear")}
        for end, joints in self.joints.items():
            for j in joints:
                if j.type not in ("revolute", "continuous"):
                    raise ValueError(f"[flippers] {end}={j.name!r} is a {j.type} joint of {tree.origin}; allowed: "
                                     "a revolute or continuous joint")
        self.flat_rad = m.flat_angles_rad()
        self.seat = m.get("seat", "link")
        if self.seat is not None:
            tree.link(self.seat, "[seat] link")
        self.frame = self._frame()

    # --- frames ---------------------------------------------------------------------------
    def _in_chassis(self, link: str) -> np.ndarray:
        """The link's pose in the chassis link's frame (joints at 0)."""
        return np.linalg.inv(self.tree.poses[self.chassis]) @ self.tree.poses[link]

    def _frame(self) -> np.ndarray:
        """The description's frame in the chassis link's: at the midpoint of the four flipper pivots, with
        the chassis link's axes (x forward, z up, as REP 103 has a base link)."""
        pivots = {end: [self._in_chassis(j.child)[:3, 3] for j in js] for end, js in self.joints.items()}
        for end, (left, right) in pivots.items():
            if np.max(np.abs((left - right)[[0, 2]])) > AXLE_TOLERANCE_M:
                raise ValueError(f"{self.tree.origin}: the [flippers] {end} joints pivot at x, z = "
                                 f"{g(left[0])}, {g(left[2])} and {g(right[0])}, {g(right[2])}; allowed: one axle "
                                 f"(within {AXLE_TOLERANCE_M:g} m), as the description's flipper pair has")
        front, rear = (np.mean(pivots[e], axis=0) for e in ("front", "rear"))
        if abs(front[2] - rear[2]) > AXLE_TOLERANCE_M or front[0] <= rear[0]:
            raise ValueError(f"{self.tree.origin}: the [flippers] front axle (x {g(front[0])}, z {g(front[2])}) and "
                             f"rear axle (x {g(rear[0])}, z {g(rear[2])}) must be at one height with the front one "
                             "ahead (larger x in the chassis link's frame)")
        self.axle_spacing_m = float(front[0] - rear[0])
        frame = np.eye(4)
        frame[:3, 3] = (front + rear) / 2
        self.notes.append(f"frame: the description's origin (the axles' midpoint) is at {vec(frame[:3, 3])} in "
                          f"link {self.chassis!r}; its axes are taken as x forward, z up")
        return frame

    def pose(self, link: str) -> np.ndarray:
        """The link's pose in the description's frame."""
        return np.linalg.inv(self.frame) @ self._in_chassis(link)

    def points(self, links: list[str], frame: np.ndarray | None = None) -> np.ndarray:
        """The links' geometry corners in the description's frame (or in ``frame``, given in it)."""
        to = np.linalg.inv(frame) if frame is not None else np.eye(4)
        parts = []
        for link in links:
            pose = to @ self.pose(link)
            parts.append(self.tree.corners(link) @ pose[:3, :3].T + pose[:3, 3])
        return np.concatenate(parts) if parts else np.zeros((0, 3))

    def flipper_boxes(self, groups: dict[str, list[str]]) -> list[tuple[str, object, np.ndarray, np.ndarray]]:
        """Each flipper's bounding box (end, joint, low corner, high corner) with its joint at the pair's
        flat angle, about its pivot in the description's axes: the flipper as the description holds it,
        lying flat. Flippers without geometry are left out."""
        out = []
        for end, joints in self.joints.items():
            for j in joints:
                pose = self.pose(j.child)
                axis = np.asarray(j.axis if j.axis is not None else (1, 0, 0), float)
                turn = pose @ _rotation(axis, self.flat_rad[end]) @ np.linalg.inv(pose)  # about the joint
                pivot = np.eye(4)  # the description's axes at the pivot, whatever the joint's own rotation
                pivot[:3, 3] = pose[:3, 3]
                lo, hi = box(self.points(groups[j.child], np.linalg.inv(turn) @ pivot))
                if lo is not None:
                    out.append((end, j, lo, hi))
        return out

    # --- masses ---------------------------------------------------------------------------
    def groups(self) -> dict[str, list[str]]:
        """Each mapped link's group: itself and the links whose nearest mapped ancestor it is; every link
        with no mapped ancestor joins the chassis."""
        mapped = [self.chassis, *(self.tracks or ()), *(j.child for js in self.joints.values() for j in js)]
        mapped += [self.seat] if self.seat else []
        groups: dict[str, list[str]] = {name: [] for name in mapped}
        for link in self.tree.model.link_map:
            up = link
            while up not in groups and up in self.tree.parent_joint:
                up = self.tree.parent_joint[up].parent
            groups[up if up in groups else self.chassis].append(link)
        return groups

    def mass(self, group: list[str], field: str, head: str) -> float:
        """The URDF mass of ``group`` (the part of mapped link ``head``, the description's ``field``),
        noting the other links it carries.

        Raises:
            ValueError: The group weighs nothing (no ``<inertial>``), naming the URDF and ``head``.
        """
        total = math.fsum(self.tree.mass_kg(link) for link in group)
        if total <= 0:
            raise ValueError(f"{self.tree.origin}: link {head!r} ({field}) and the links under it have no mass; "
                             "allowed: an <inertial><mass value> above 0")
        others = [link for link in group if link != head]
        if others:
            self.notes.append(f"{field}: link {head!r} carries the mass of {', '.join(others)}")
        return total


def _rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """The 4x4 turn by ``angle_rad`` about ``axis`` through the origin (Rodrigues' formula)."""
    k = axis / np.linalg.norm(axis)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    out = np.eye(4)
    out[:3, :3] = np.eye(3) + math.sin(angle_rad) * cross + (1 - math.cos(angle_rad)) * cross @ cross
    return out


def box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
    """The bounding box (low corner, high corner) of ``points``, or (None, None) for no points."""
    return (points.min(axis=0), points.max(axis=0)) if len(points) else (None, None)


def measured(imp: ImportFrame, table: str, key: str, value: float | None, how: str, what: str) -> float:
    """The map's ``[table] key`` where it states one, else ``value`` (measured ``how`` on ``what``; None:
    there was no geometry to measure), noted either way.

    Raises:
        ValueError: Neither the map states the key nor is there geometry to measure it on.
    """
    given = imp.map.get(table, key)
    if given is not None:
        found = "no geometry" if value is None else g(value)
        imp.notes.append(f"{table}.{key}: {given!r} from the map file (measured {how}: {found})")
        return float(given)
    if value is None:
        raise ValueError(f"{imp.tree.origin}: {what} have no <collision> or <visual> geometry to measure {table}."
                         f"{key} on; allowed: geometry there, or [{table}] {key} in the map file")
    imp.notes.append(f"{table}.{key}: {g(value)}, measured {how}")
    return round(float(value), GEOMETRY_DECIMALS)
