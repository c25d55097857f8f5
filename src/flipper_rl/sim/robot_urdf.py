"""Reading a URDF (or a xacro file expanding to one) for the robot import
(:mod:`flipper_rl.sim.robot_import`): the link tree, each link's pose at the zero joint configuration,
its mass and the corners of its geometry, all with maintained libraries (``xacro`` to expand,
``yourdfpy`` to parse, ``trimesh`` for meshes).

Every error is one line naming the file (``URDF 'path'``) and the link, joint or element.
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PackageDirs = dict[str, Path]
"""``package://NAME/...`` mesh URIs: the folder each package NAME stands for."""


@dataclass(frozen=True)
class UrdfTree:
    """A parsed URDF and what the import reads off it.

    Attributes:
        origin: ``URDF 'path'``, the prefix of every error about the file.
        model: The yourdfpy model.
        root: The link that is no joint's child.
        poses: Each link's pose in the root frame with every joint at 0 (4x4).
        parent_joint: Each link's joint from its parent (absent for the root).
        resolve: Mesh URI -> file (``package://`` through the map file's [packages]).
    """

    origin: str
    model: object
    root: str
    poses: dict[str, np.ndarray]
    parent_joint: dict[str, object]
    resolve: Callable[[str], Path]

    def joint(self, name: str, field: str) -> object:
        """The joint ``name`` (named by the map file's ``field``)."""
        return self._named("joint", self.model.joint_map, name, field)

    def link(self, name: str, field: str) -> object:
        """The link ``name`` (named by the map file's ``field``)."""
        return self._named("link", self.model.link_map, name, field)

    def _named(self, kind: str, table: dict, name: str, field: str) -> object:
        if name not in table:
            raise ValueError(f"{field}={name!r} is not a {kind} of {self.origin}; allowed: {', '.join(sorted(table))}")
        return table[name]

    def mass_kg(self, link: str) -> float:
        """The link's ``<inertial><mass>`` (0 where it has no ``<inertial>``)."""
        inertial = self.model.link_map[link].inertial
        return 0.0 if inertial is None or inertial.mass is None else float(inertial.mass)

    def corners(self, link: str) -> np.ndarray:
        """Points bounding the link's geometry in its own frame, (n, 3): its collision geometry, or its
        visual geometry where it has none (a mesh through trimesh; a box, cylinder or sphere through the
        corners of its own bounding box). Empty (0, 3) for a link without geometry."""
        entry = self.model.link_map[link]
        shapes = entry.collisions or entry.visuals
        points = [self._shape_points(link, s) for s in shapes if s.geometry is not None]
        return np.concatenate(points) if points else np.zeros((0, 3))

    def _shape_points(self, link: str, shape) -> np.ndarray:
        g = shape.geometry
        if g.box is not None:
            half = np.asarray(g.box.size, float) / 2
        elif g.cylinder is not None:
            half = np.array([g.cylinder.radius, g.cylinder.radius, g.cylinder.length / 2])
        elif g.sphere is not None:
            half = np.full(3, float(g.sphere.radius))
        elif g.mesh is not None:
            half = None
        else:
            raise ValueError(f"{self.origin}: link {link!r} has a <geometry> with no box, cylinder, sphere or mesh")
        if half is not None:
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        else:
            local = self._mesh_vertices(link, g.mesh)
        pose = np.eye(4) if shape.origin is None else np.asarray(shape.origin, float)
        return local @ pose[:3, :3].T + pose[:3, 3]

    def _mesh_vertices(self, link: str, mesh) -> np.ndarray:
        import trimesh  # only a robot with meshes needs it loaded

        path = self.resolve(mesh.filename)
        try:
            loaded = trimesh.load(str(path), force="mesh")
        except Exception as exc:  # trimesh raises many kinds (OSError, ValueError, its own) for a bad file
            raise ValueError(f"{self.origin}: link {link!r} mesh {mesh.filename!r} ({path}) cannot be read: "
                             f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
        vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), float)
        if len(vertices) == 0:
            raise ValueError(f"{self.origin}: link {link!r} mesh {mesh.filename!r} ({path}) has no vertices")
        scale = np.ones(3) if mesh.scale is None else np.broadcast_to(np.asarray(mesh.scale, float), (3,))
        return vertices * scale


def _text(path: Path, xacro_args: dict[str, str], packages: PackageDirs, origin: str, map_origin: str,
          xacro_env: dict[str, str] | None = None) -> bytes:
    """The URDF's XML: the file, or the xacro file expanded with ``xacro_args`` (``$(find NAME)`` through
    ``packages``, ``$(env NAME)`` and ``$(optenv NAME DEFAULT)`` through ``xacro_env`` alone)."""
    if not path.is_file():
        raise ValueError(f"{origin} cannot be read: no such file; allowed: a .urdf or .xacro file")
    if not path.name.endswith(".xacro"):
        return path.read_bytes()
    import xacro
    from xacro import substitution_args

    env = dict(xacro_env or {})

    def find(name: str) -> str:
        if name not in packages:
            raise ValueError(f"$(find {name}): [packages] of {map_origin} has no {name!r}; allowed: "
                             f"{', '.join(packages) or 'none given'}")
        return str(packages[name].resolve())  # xacro reads an include relative to the including file

    def getenv(name: str) -> str:
        if name not in env:
            raise ValueError(f"$(env {name}): [xacro] env of {map_origin} has no {name!r}; allowed: "
                             f"{', '.join(env) or 'none given'} (the shell's environment is not read)")
        return env[name]

    def optenv(name: str, default: str = "") -> str:
        return env.get(name, default)

    # xacro finds packages through ROS 2's ament index, which a robot checked out without ROS lacks: the
    # map file's [packages] stand in for it. Its environment is the map's [xacro] env, not the shell's, so
    # that the import depends on its two files only. xacro 2.x looks each up through these functions (and
    # $(eval ...) through _eval_dict); another xacro keeps its own, and [packages] then serve meshes alone.
    stand_ins = {"_eval_find": find, "_eval_env": getenv, "_eval_optenv": optenv}
    saved = {name: getattr(substitution_args, name) for name in stand_ins if hasattr(substitution_args, name)}
    eval_dict = getattr(substitution_args, "_eval_dict", {})
    saved_eval = {key: eval_dict[key] for key in ("find", "env", "optenv") if key in eval_dict}
    for name in saved:
        setattr(substitution_args, name, stand_ins[name])
    eval_dict.update({key: stand_ins[f"_eval_{key}"] for key in saved_eval})
    try:
        doc = xacro.process_file(str(path), mappings=dict(xacro_args))
    except Exception as exc:  # xacro raises XacroException, but also NameError, KeyError... from its eval
        raise ValueError(f"{origin}: xacro cannot expand it: {' '.join(str(exc).split()) or type(exc).__name__}"
                         ) from None
    finally:
        for name, function in saved.items():
            setattr(substitution_args, name, function)
        eval_dict.update(saved_eval)
    return doc.toxml().encode()


def _resolver(path: Path, packages: PackageDirs, origin: str, map_origin: str) -> Callable[[str], Path]:
    """Mesh URI -> file: ``package://NAME/rest`` through ``packages``, ``file://`` as is, anything else
    relative to the URDF's folder (as ROS resolves them)."""

    def resolve(uri: str) -> Path:
        if uri.startswith("package://"):
            name, _, rest = uri[len("package://"):].partition("/")
            if name not in packages:
                raise ValueError(f"{origin}: mesh {uri!r} names package {name!r}, which [packages] of "
                                 f"{map_origin} does not; allowed: {', '.join(packages) or 'none given'}")
            return packages[name] / rest
        if uri.startswith("file://"):
            return Path(uri[len("file://"):])
        return path.parent / uri

    return resolve


def read_urdf(path: Path, xacro_args: dict[str, str] | None = None, packages: PackageDirs | None = None,
              map_origin: str = "the map file", xacro_env: dict[str, str] | None = None) -> UrdfTree:
    """Parse a URDF or xacro file and pose its links at the zero joint configuration.

    Args:
        path: The .urdf, or a .xacro file (expanded with ``xacro_args``).
        xacro_args: xacro's ``$(arg NAME)`` values.
        packages: The folder of each ``package://NAME`` that its meshes name.
        map_origin: Where ``packages`` came from, for an error about them.
        xacro_env: The environment variables xacro's ``$(env)`` and ``$(optenv)`` see (no others).

    Raises:
        ValueError: An unreadable file, a xacro error, malformed XML, a bad value yourdfpy refuses, or a
            link tree that is not one tree; each naming the file.
    """
    import yourdfpy

    origin = f"URDF {str(path)!r}"
    packages = dict(packages or {})
    text = _text(Path(path), xacro_args or {}, packages, origin, map_origin, xacro_env)
    try:
        root_element = ET.fromstring(text)  # yourdfpy recovers from broken XML; a file must be well formed
    except ET.ParseError as exc:
        raise ValueError(f"{origin} is not well-formed XML: {exc}") from None
    if root_element.tag != "robot":
        raise ValueError(f"{origin}: the root element is <{root_element.tag}>; allowed: <robot>")
    try:
        model = yourdfpy.URDF.load(io.BytesIO(text), build_scene_graph=False, load_meshes=False)
    except Exception as exc:  # yourdfpy passes on float() and lxml errors unwrapped
        raise ValueError(f"{origin} cannot be parsed: {' '.join(str(exc).split())}") from None
    parent_joint = {}
    for joint in model.robot.joints:
        if joint.child in parent_joint:
            raise ValueError(f"{origin}: link {joint.child!r} is the child of two joints; allowed: one")
        for end in (joint.parent, joint.child):
            if end not in model.link_map:
                raise ValueError(f"{origin}: joint {joint.name!r} names link {end!r}, which is not in the file")
        parent_joint[joint.child] = joint
    roots = [name for name in model.link_map if name not in parent_joint]
    if len(roots) != 1:
        raise ValueError(f"{origin}: the links form {len(roots)} trees (roots {', '.join(roots) or 'none'}); "
                         "allowed: one tree")
    poses = {roots[0]: np.eye(4)}
    pending = [roots[0]]
    while pending:  # parents before children: every joint at 0 is its <origin> alone
        parent = pending.pop()
        for child, joint in parent_joint.items():
            if joint.parent == parent:
                offset = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
                poses[child] = poses[parent] @ offset
                pending.append(child)
    if len(poses) != len(model.link_map):  # a loop of joints never reaches the root
        raise ValueError(f"{origin}: links {', '.join(sorted(set(model.link_map) - set(poses)))} are in a loop "
                         "of joints; allowed: a tree")
    resolve = _resolver(Path(path), packages, origin, map_origin)
    return UrdfTree(origin, model, roots[0], poses, parent_joint, resolve)
