"""The cells of a robustness matrix: a terrain and env keywords each, the named matrices, and matrices
read from a JSON or TOML file (:mod:`flipper_rl.experiments.robustness` runs them)."""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from flipper_rl.experiments.robustness_report import plain
from flipper_rl.sim.terrain.catalogue import TERRAINS, env_id_for

_FOLDER_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._=+-]*$")
CELL_KEYS = ("name", "terrain", "env_kwargs", "label")


@dataclasses.dataclass(frozen=True)
class Cell:
    """One column of conditions: a terrain and extra ``gymnasium.make`` keywords.

    Attributes:
        name: Folder-safe id (letters, digits, ``. _ = + -``), unique in its matrix.
        terrain: A :data:`~flipper_rl.sim.terrain.catalogue.TERRAINS` name; it picks the env id.
        env_kwargs: Extra keywords of ``gymnasium.make`` (e.g. ``{"belt_speed_mps": 0.15}``).
        label: Human text for the tables.
    """

    name: str
    terrain: str
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _FOLDER_NAME.match(self.name):
            raise ValueError(f"cell name={self.name!r} is not allowed: letters, digits and . _ = + - "
                             "(it names a folder), starting with a letter or digit")
        if self.terrain not in TERRAINS:
            raise ValueError(f"cell {self.name!r}: terrain={self.terrain!r} is not known; allowed: "
                             f"{', '.join(TERRAINS)}")
        if not isinstance(self.env_kwargs, dict) or not all(isinstance(k, str) for k in self.env_kwargs):
            raise ValueError(f"cell {self.name!r}: env_kwargs={self.env_kwargs!r} must be a dict of keyword names")
        if "terrain" in self.env_kwargs:
            raise ValueError(f"cell {self.name!r}: env_kwargs must not hold 'terrain' (the cell's terrain field)")
        if not isinstance(self.label, str):
            raise ValueError(f"cell {self.name!r}: label={self.label!r} must be a string")
        plain(self.env_kwargs, f"cell {self.name!r} env_kwargs")

    @property
    def env_id(self) -> str:
        return env_id_for(self.terrain)

    def to_json(self) -> dict:
        return {"name": self.name, "terrain": self.terrain, "label": self.label or self.name,
                "env_kwargs": plain(self.env_kwargs, self.name)}


def grid(terrains: Sequence[str], keyword: str, values: Sequence, unit: str = "") -> tuple[Cell, ...]:
    """One cell per (terrain, value of one env keyword): a one-factor matrix."""
    def text(v):
        return f"{v:g}" if isinstance(v, int | float) and not isinstance(v, bool) else str(v)
    return tuple(Cell(f"{t}_{keyword}={text(v)}", t, {keyword: v}, f"{t}, {keyword} {text(v)}{unit}")
                 for t in terrains for v in values)


PASSENGERS = ((40.0, 0.20), (60.0, 0.22), (80.0, 0.25), (100.0, 0.26), (120.0, 0.36))
"""The passenger cells: (mass kg, seated centre of mass above the seat pan m). 100 and 120 kg are the
real-passenger issue's hardest cells (the 22 kg payload's 0.16 m raised by 0.1 and 0.2 m); the others
are adults' seated centres of mass about a quarter metre above the seat."""
PASSENGER_TERRAINS = ("heldout", "stairs-down-heldout", "mixed-heldout")
"""Held-out flights up, flights down and mixed courses."""


def passenger_cells(robot: str, extra: dict | None = None, suffix: str = "",
                    terrains: Sequence[str] = PASSENGER_TERRAINS,
                    passengers: Sequence[tuple[float, float]] = PASSENGERS) -> tuple[Cell, ...]:
    """One cell per (terrain, passenger) on ``robot``, with ``extra`` env keywords: by default the held-out
    flights up, flights down and mixed courses and every passenger of :data:`PASSENGERS`."""
    return tuple(Cell(f"{terrain}_{kg:g}kg{suffix}", terrain,
                      {"robot": robot, "passenger_kg": kg, "passenger_com_above_seat_m": com, **(extra or {})},
                      f"{terrain}, {kg:g} kg (CoM {com:g} m above the seat){suffix.replace('_', ' ')}")
                 for terrain in terrains for kg, com in passengers)


COMFORT_PASSENGERS = ((80.0, 0.25), (120.0, 0.36))
"""The ride issue's passengers: an 80 kg adult and the heaviest cell."""


COMFORT_PHYSICS_DT_S = 0.00125
"""The physics time step of the comfort cells: at the env's 2.5 ms the seat's a_v is about twice what it
converges to (1.25 ms is within about 10 % of 0.625 ms; ``benchmarks/comfort_convergence.py``)."""


def comfort_cells(extra: dict | None = None, suffix: str = "") -> tuple[Cell, ...]:
    """Held-out flights up and down with 80 and 120 kg on ``tracked-chair-cushion`` (a seat cushion under the
    passenger), at :data:`COMFORT_PHYSICS_DT_S`: the cells whose seat figures measure the controller."""
    return tuple(Cell(f"{terrain}_{kg:g}kg_cushion{suffix}", terrain,
                      {"robot": "tracked-chair-cushion", "passenger_kg": kg, "passenger_com_above_seat_m": com,
                       "physics_dt_s": COMFORT_PHYSICS_DT_S, **(extra or {})},
                      f"{terrain}, {kg:g} kg, cushion{suffix.replace('_', ' ')}")
                 for terrain in ("heldout", "stairs-down-heldout") for kg, com in COMFORT_PASSENGERS)


ASYMMETRIC_TERRAINS = ("stairs-yaw-heldout", "side-step-heldout", "side-slope-heldout")
"""The held-out halves of the ground that differs left and right (docs/terrains.md)."""
ASYMMETRIC_ROBOTS = ("b-free", "markhor")
"""The paper's robot and the imported Markhor (docs/robots.md)."""
ROUGH_TERRAINS = ("rough-heldout", "mixed-rough-heldout")
"""The held-out halves of the heightfield patches, alone and in mixed courses (docs/terrains.md): a matrix
of their own, so that ``asymmetric``'s cells (and its record, docs/robustness/asymmetric-scripted-100) stay."""


CARRY_KWARGS: dict[str, Any] = {"actions": ["flippers", "seat", "speed"], "physics_dt_s": COMFORT_PHYSICS_DT_S}
"""The passenger chair's cells beside their passenger: every lever, at the step where the seat's figures
converge, as ``flipper_rl/PassengerChair-v0`` has them."""
CARRY_BEYOND_TERRAINS = ("beyond-slippery-heldout", "beyond-steep-heldout", "beyond-high-step-heldout")
"""The held-out halves of the ground beyond the chair on purpose (docs/carry-beyond.md): flights too
slippery, flights too steep, steps too high."""


MATRICES: dict[str, tuple[Cell, ...]] = {
    # The every-controller table's comfort columns: b-free (every controller but the passenger ones is
    # trained on it) with a cushion under its 22 kg payload, the paper's flight and the held-out flights.
    "comfort-b-free": tuple(Cell(f"{terrain}_cushion", terrain,
                                 {"robot": "b-free-cushion", "physics_dt_s": COMFORT_PHYSICS_DT_S},
                                 f"{terrain}, b-free, 22 kg, cushion") for terrain in ("standard", "heldout")),
    "comfort-chair": comfort_cells(),
    "comfort-chair-speed": comfort_cells({"actions": ["flippers", "speed"]}, "_speed"),
    "belt-speed": grid(("heldout", "stairs-down-heldout"), "belt_speed_mps", (0.15, 0.2, 0.25), " m/s"),
    **{name: passenger_cells(robot) for name, robot in (("passenger", "b-free"), ("passenger-chair", "tracked-chair"))},
    **{name: passenger_cells("tracked-chair", extra, suffix) for name, extra, suffix in (
        ("passenger-chair-fixed-seat", {"seat_levelling": False}, "_fixed_seat"),
        ("passenger-chair-speed", {"actions": ["flippers", "speed"]}, "_speed"),
        ("sensors-chair", {"randomization": "sensors:heldout"}, "_sensors"),
        ("full-chair", {"randomization": "full:heldout"}, "_full"))},
    # ground that differs left and right, on the paper's robot and the imported Markhor: roll matters here
    # (rough: the heightfield patches)
    **{name: tuple(Cell(f"{terrain}_{robot}", terrain, {"robot": robot}, f"{terrain}, {robot}")
                   for terrain in terrains for robot in ASYMMETRIC_ROBOTS)
       for name, terrains in (("asymmetric", ASYMMETRIC_TERRAINS), ("rough", ROUGH_TERRAINS))},
    # the chair that carries a person (flipper_rl/PassengerChair-v0's robot and levers), nominal and under
    # the held-out half of the `full` randomisation, each cell's passenger kept (docs/guard.md)
    # and the same with a driver who keeps it on the centre line (envs/steering.py: the belts cannot steer)
    **{name: passenger_cells("tracked-chair-cushion", extra, suffix) for name, extra, suffix in (
        ("carry", CARRY_KWARGS, "_carry"),
        ("carry-full", {**CARRY_KWARGS, "randomization": "full:heldout"}, "_carry_full"),
        ("carry-steered", {**CARRY_KWARGS, "steering": "centre-line"}, "_carry_steered"),
        ("carry-full-steered", {**CARRY_KWARGS, "randomization": "full:heldout", "steering": "centre-line"},
         "_carry_full_steered"))},
    # its mixed courses alone, where the chair drove off the course's side (docs/carry-mixed.md)
    "carry-mixed-steered": passenger_cells("tracked-chair-cushion", {**CARRY_KWARGS, "steering": "centre-line"},
                                           "_carry_steered", ("mixed-heldout",)),
    # the same chair on ground it cannot climb, on purpose: success is impossible, the figure is its tip-overs
    "carry-beyond": passenger_cells("tracked-chair-cushion", CARRY_KWARGS, "_carry", CARRY_BEYOND_TERRAINS,
                                    COMFORT_PASSENGERS),
}
"""Named matrices (``--matrix NAME``)."""


def check_cells(cells: Sequence[Cell]) -> tuple[Cell, ...]:
    """``cells`` as a tuple, refusing an empty matrix, a non-cell or two cells of one name."""
    cells = tuple(cells)
    if not cells or not all(isinstance(c, Cell) for c in cells):
        raise ValueError(f"a matrix must be a non-empty sequence of Cell, not {cells!r}")
    names = [c.name for c in cells]
    doubles = sorted({n for n in names if names.count(n) > 1})
    if doubles:
        raise ValueError(f"cell name(s) {', '.join(doubles)} appear more than once in the matrix")
    return cells


def on_robot(cells: Sequence[Cell], robot: dict[str, Any]) -> tuple[Cell, ...]:
    """``cells`` with their robot (and a URDF robot's map file) replaced by ``robot``, env kwargs naming
    ``robot`` and, for a URDF, ``robot_map``: the matrix's conditions on another machine. The names stay (the
    output folder tells the matrices apart); the labels say which robot."""
    return tuple(dataclasses.replace(c, env_kwargs={**{k: v for k, v in c.env_kwargs.items() if k != "robot_map"},
                                                    **robot}, label=f"{c.label or c.name}, on {robot['robot']}")
                 for c in cells)


def resolve_matrix(matrix: str | Path) -> tuple[str, tuple[Cell, ...]]:
    """(name, cells) of a named matrix or of a ``.json`` / ``.toml`` file of cells.

    A file holds a list of cells (JSON: a list, or ``{"cells": [...]}``; TOML: ``[[cells]]`` tables),
    each with ``name``, ``terrain`` and optionally ``env_kwargs`` and ``label``.

    Raises:
        ValueError: Neither a named matrix nor a readable file of valid cells (naming what is wrong).
    """
    if isinstance(matrix, str) and matrix in MATRICES:
        return matrix, MATRICES[matrix]
    path = Path(matrix)
    if path.suffix.lower() not in (".json", ".toml") or not path.is_file():
        raise ValueError(f"matrix {str(matrix)!r} is neither a named matrix ({', '.join(MATRICES)}) "
                         "nor an existing .json / .toml file of cells")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"matrix file {path} cannot be read: {exc}") from None
    if isinstance(data, dict) and set(data) == {"cells"}:
        data = data["cells"]
    if not isinstance(data, list) or not data:
        raise ValueError(f"matrix file {path} must hold a non-empty list of cells (TOML: [[cells]] tables)")
    cells = []
    for i, item in enumerate(data, 1):
        bad = sorted(set(item) - set(CELL_KEYS)) if isinstance(item, dict) else None
        if bad is None or bad or not {"name", "terrain"} <= set(item):
            raise ValueError(f"matrix file {path}, cell {i}: {item!r} must be a table of name, terrain and "
                             f"optionally env_kwargs, label{f' (unknown: {bad})' if bad else ''}")
        try:
            cells.append(Cell(**item))
        except ValueError as exc:
            raise ValueError(f"matrix file {path}, cell {i}: {exc}") from None
    return path.stem, check_cells(cells)


