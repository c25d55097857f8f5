"""Courses: terrain sections in a row along the drive direction (stairs up and down, curbs, ramps).

A :class:`CourseSpec` is a sequence of sections (:mod:`flipper_rl.sim.terrain.sections`): ``Flat``
floor, ``Flight`` of stairs up or down (a ``curb`` is a one-step flight), ``Ramp`` up or down. Course
coordinates as for :class:`~flipper_rl.sim.terrain.stairs.StairSpec`: the robot starts at x = 0 facing
+x with the front of its tracks at ``TRACK_HALF_LENGTH_M``; the first section (a ``Flat``, the
approach) starts there; the course is centred on y = 0; its lowest surface is the floor plane z = 0,
so a course that starts by going down starts on a raised platform.

A :class:`CourseSpec` is a :class:`~flipper_rl.sim.terrain.base.TerrainSpec`, the interface the env,
the privileged state and the scripted controller read, as a ``StairSpec`` is.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property

from flipper_rl.sim.robot import TRACK_HALF_LENGTH_M
from flipper_rl.sim.terrain.base import LIMITS, NOSING_RADIUS_M, Feature
from flipper_rl.sim.terrain.sections import SECTION_TYPES, Flat, Flight
from flipper_rl.validation import check_number, show

REAR_PLATFORM_M = 1.5
"""Floor behind the start (at the start's height), so the rear camera and flippers meet ground."""
RAMP_THICKNESS_M = 0.1
"""How far a ramp's slab reaches below the floor (its underside is never seen or touched)."""
MAX_SECTIONS = 24
"""Most sections in a course."""


@dataclass(frozen=True)
class _Piece:
    """A straight piece of the surface profile from (x0, z0) to (x1, z1)."""

    x0: float
    x1: float
    z0: float
    z1: float


@dataclass(frozen=True)
class CourseSpec:
    """A course: sections in a row, one surface friction, the goal on the last flat.

    Attributes:
        sections: The sections in driving order; the first and the last are :class:`Flat`
            (the approach, measured from the front of the tracks, and the run-out).
        goal_distance_m: Goal line on the last flat, measured from its start (m); reached
            when the chassis centre crosses it.
        width_m: Width of the course (m).
        friction: Sliding friction coefficient of every surface.
        kind: A label (``"stairs-down"``, ``"curb"``, ``"ramp"``, ``"mixed"``, ...) for tables.
    """

    sections: tuple = (Flat(0.6), Flight(down=True), Flat(1.5))
    goal_distance_m: float = 0.6
    width_m: float = 1.6
    friction: float = 0.65
    kind: str = "course"

    # A course is met head on (the TerrainSpec's start pose).
    start_y_m = 0.0
    start_yaw_rad = 0.0
    start_roll_rad = 0.0

    def __post_init__(self) -> None:
        sections = self.sections
        if not isinstance(sections, (tuple, list)) or not 2 <= len(sections) <= MAX_SECTIONS:
            raise ValueError(f"sections={show(sections)}; allowed: a tuple of 2 to {MAX_SECTIONS} sections "
                             "(Flat, Flight, Ramp)")
        for i, section in enumerate(sections):
            if not isinstance(section, SECTION_TYPES):
                raise ValueError(f"sections[{i}]={show(section)}; allowed: Flat, Flight or Ramp")
        if not isinstance(sections[0], Flat) or not isinstance(sections[-1], Flat):
            raise ValueError("sections must start with a Flat (the approach) and end with a Flat (the goal's)")
        object.__setattr__(self, "sections", tuple(sections))
        last = sections[-1].length_m
        object.__setattr__(self, "goal_distance_m", check_number("goal_distance_m", self.goal_distance_m,
                                                                 ge=LIMITS["goal_distance_m"][0], le=last - 0.2))
        for name in ("width_m", "friction"):
            lo, hi = LIMITS[name]
            object.__setattr__(self, name, check_number(name, getattr(self, name), ge=lo, le=hi))
        if not isinstance(self.kind, str) or not self.kind:
            raise ValueError(f"kind={show(self.kind)}; allowed: a non-empty label")

    # --- geometry ----------------------------------------------------------------------
    @cached_property
    def _shape(self) -> tuple[list[_Piece], list[Feature]]:
        """The surface as straight pieces, and the obstacles as features, lowest surface at z = 0.

        Computed once per course (the spec is frozen): the scripted controller and the privileged
        state read it every control step."""
        pieces: list[_Piece] = []
        features: list[Feature] = []
        x, z = TRACK_HALF_LENGTH_M, 0.0
        for s in self.sections:
            if isinstance(s, Flat):
                pieces.append(_Piece(x, x + s.length_m, z, z))
                x += s.length_m
            elif isinstance(s, Flight):
                sign = -1.0 if s.down else 1.0
                start = x
                for _ in range(s.num_steps):
                    if not s.down:
                        z += s.rise_m
                    pieces.append(_Piece(x, x + s.tread_m, z, z))
                    x += s.tread_m
                    if s.down:
                        z -= s.rise_m
                x_start, x_end = (start + s.tread_m, x) if s.down else (start, x)
                features.append(Feature(up=not s.down, x_start=x_start, x_end=x_end,
                                        slope_rad=math.atan2(s.rise_m, s.tread_m), rise_m=sign * s.rise_m,
                                        tread_m=s.tread_m, num_steps=s.num_steps))
            else:  # Ramp
                dz = s.rise_m * (-1.0 if s.down else 1.0)
                pieces.append(_Piece(x, x + s.length_m, z, z + dz))
                features.append(Feature(up=not s.down, x_start=x, x_end=x + s.length_m,
                                        slope_rad=math.radians(s.slope_deg), rise_m=dz, tread_m=s.length_m,
                                        num_steps=0))
                x, z = x + s.length_m, z + dz
        low = min(min(p.z0, p.z1) for p in pieces)
        pieces = [_Piece(p.x0, p.x1, p.z0 - low, p.z1 - low) for p in pieces]
        return pieces, features

    @staticmethod
    def _height(pieces: list[_Piece], x_m: float) -> float:
        if x_m < pieces[0].x0:
            return pieces[0].z0
        for p in pieces:
            if x_m < p.x1:
                return p.z0 if p.z0 == p.z1 else p.z0 + (p.z1 - p.z0) * (x_m - p.x0) / (p.x1 - p.x0)
        return pieces[-1].z1

    def floor_height(self, x_m: float, y_m: float = 0.0) -> float:
        """Height of the surface under course position ``x_m`` (the start platform extends behind; the
        same at every ``y_m``)."""
        return self._height(self._shape[0], x_m)

    def features(self) -> tuple[Feature, ...]:
        """The obstacles in driving order."""
        return tuple(self._shape[1])

    @property
    def start_height_m(self) -> float:
        return self._shape[0][0].z0

    @property
    def goal_x(self) -> float:
        return self._shape[0][-1].x0 + self.goal_distance_m

    @property
    def goal_height_m(self) -> float:
        return self._shape[0][-1].z0

    @property
    def end_x(self) -> float:
        return self._shape[0][-1].x1

    @property
    def height_m(self) -> float:
        """Highest surface of the course above the floor (m)."""
        return max(max(p.z0, p.z1) for p in self._shape[0])

    def progress(self, x_m: float) -> float:
        """Share of the way from the start to the goal line at course position ``x_m``, 0..1."""
        return float(min(max(x_m / self.goal_x, 0.0), 1.0))

    def to_dict(self) -> dict:
        return {"kind": self.kind, "goal_distance_m": self.goal_distance_m, "width_m": self.width_m,
                "friction": self.friction,
                "sections": [{"type": type(s).__name__, **asdict(s)} for s in self.sections]}

    # --- MJCF --------------------------------------------------------------------------
    def mjcf(self) -> str:
        """Worldbody MJCF: the floor plane, one solid column per raised level piece, ramp slabs.

        As on :func:`~flipper_rl.sim.terrain.stairs.stairs_mjcf`, a convex edge is rounded (radius
        ``NOSING_RADIUS_M``, geom group 2, which the depth rays skip): against a sharp box edge
        the belt's surface velocity turns partly into a push along the contact normal.
        """
        return self._mjcf(-self.width_m / 2, self.width_m / 2)

    def _mjcf(self, y_lo_m: float, y_hi_m: float) -> str:
        """:meth:`mjcf` with the raised pieces spanning ``y_lo_m``..``y_hi_m`` only (the floor plane and
        the goal site span everything): a course under one track is the same profile over half the width."""
        pieces, _ = self._shape
        fr = f"{self.friction:.4f} 0.005 0.0001"
        hw = (y_hi_m - y_lo_m) / 2
        yc_m = (y_lo_m + y_hi_m) / 2
        yc = f"{yc_m:.5f}" if yc_m else "0"  # "0" on a full-width course: its MJCF text as it always was
        r = NOSING_RADIUS_M
        lines = [f'<geom name="floor" type="plane" size="0 0 0.05" material="floor" friction="{fr}" '
                 'class="terrain"/>']
        # The start platform reaches behind the robot.
        first = pieces[0]
        pieces = [_Piece(first.x0 - REAR_PLATFORM_M, first.x1, first.z0, first.z1), *pieces[1:]]
        for i, p in enumerate(pieces):
            common = f'friction="{fr}" material="{"stair_a" if i % 2 else "stair_b"}" class="terrain"'
            before = pieces[i - 1] if i > 0 else None
            after = pieces[i + 1] if i + 1 < len(pieces) else None
            if p.z0 == p.z1:
                h = p.z0
                if h <= 0.0:
                    continue
                # A convex edge where the neighbour is lower (or absent): round it, unless the piece
                # is too low for the rounding (a platform a few mm high between a curb down and a ramp up).
                roundable = h > 2 * r
                lo_edge = roundable and (before is None or before.z1 < h - 1e-9)
                hi_edge = roundable and (after is None or after.z0 < h - 1e-9)
                x0 = p.x0 + (r if lo_edge else 0.0)
                x1 = p.x1 - (r if hi_edge else 0.0)
                lines.append(f'<geom name="level_{i}" type="box" pos="{(x0 + x1) / 2:.5f} {yc} {h / 2:.5f}" '
                             f'size="{(x1 - x0) / 2:.5f} {hw:.5f} {h / 2:.5f}" {common}/>')
                for edge, xe, xc in ((lo_edge, p.x0, p.x0 + r), (hi_edge, p.x1, p.x1 - r)):
                    if not edge:
                        continue
                    xm = (xe + xc) / 2
                    lines.append(f'<geom name="edge_{i}_{xe:.3f}" type="box" pos="{xm:.5f} {yc} {(h - r) / 2:.5f}" '
                                 f'size="{r / 2:.5f} {hw:.5f} {(h - r) / 2:.5f}" group="2" {common}/>')
                    lines.append(f'<geom name="nosing_{i}_{xe:.3f}" type="cylinder" size="{r}" '
                                 f'fromto="{xc:.5f} {y_lo_m:.5f} {h - r:.5f} {xc:.5f} {y_hi_m:.5f} {h - r:.5f}" '
                                 f'group="2" {common}/>')
            else:
                # A slab whose top face runs from (x0, z0) to (x1, z1).
                angle = math.atan2(p.z1 - p.z0, p.x1 - p.x0)
                length = math.hypot(p.x1 - p.x0, p.z1 - p.z0)
                nx, nz = -math.sin(angle), math.cos(angle)
                # Thick enough that its underside is below the floor all along: seen from the side
                # the ramp is solid, and no ray or flipper finds a hollow under it.
                t = max(p.z0, p.z1) / nz + RAMP_THICKNESS_M
                cx = (p.x0 + p.x1) / 2 - nx * t / 2
                cz = (p.z0 + p.z1) / 2 - nz * t / 2
                lines.append(f'<geom name="ramp_{i}" type="box" pos="{cx:.5f} {yc} {cz:.5f}" '
                             f'axisangle="0 1 0 {-math.degrees(angle):.5f}" '
                             f'size="{length / 2 + 0.002:.5f} {hw:.5f} {t / 2:.5f}" {common}/>')
        gx, gz = self.goal_x, self.goal_height_m
        lines.append(f'<site name="goal" pos="{gx:.5f} 0 {gz + 0.005:.5f}" type="box" '
                     f'size="0.02 {self.width_m / 2:.5f} 0.005" rgba="0.1 0.9 0.2 0.8"/>')
        return "\n    ".join(lines)
