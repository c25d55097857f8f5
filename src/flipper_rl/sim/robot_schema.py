"""The schema of a robot description: :class:`RobotDescription`, its rules between parts, and
:func:`from_dict`, the one path from plain data (a parsed robot file) to a description.

The public face is :mod:`flipper_rl.sim.robot_description` (presets, files, :func:`load_robot`); this
module sits below :mod:`flipper_rl.sim.robot_mjcf` and :mod:`flipper_rl.sim.robot_settle`, which the
loader uses.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flipper_rl.sim.flipper_topology import FlipperServo, flipper_servos
from flipper_rl.sim.robot_parts import FEATURES, Cameras, Chassis, Flippers, Passenger, Seat, Servos, Tracks
from flipper_rl.validation import show

SECTIONS = {"tracks": Tracks, "flippers": Flippers, "chassis": Chassis, "seat": Seat,
            "passenger": Passenger, "servos": Servos, "cameras": Cameras}
"""The tables of a robot file and the dataclass each becomes."""


@dataclass(frozen=True)
class RobotDescription:
    """A whole robot: name, source note and its parts (see the section classes)."""

    name: str
    source: str
    tracks: Tracks
    flippers: Flippers
    chassis: Chassis
    seat: Seat
    passenger: Passenger
    servos: Servos
    cameras: Cameras

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"robot name={show(self.name)} must be non-empty text")
        if not isinstance(self.source, str):
            raise ValueError(f"robot source={show(self.source)} must be text (may be empty)")
        for key, cls in SECTIONS.items():
            if not isinstance(getattr(self, key), cls):
                raise ValueError(f"robot {key}={show(getattr(self, key))} is not a {cls.__name__}")
        self._check_fit()
        self._check_placement()

    def _check_fit(self) -> None:
        """The flippers on the track pulleys, the chassis between the tracks."""
        t, f = self.tracks, self.flippers
        if f.tip_radius_m >= t.pulley_radius_m:
            raise ValueError(f"flippers.tip_radius_m={f.tip_radius_m!r} must be below tracks.pulley_radius_m="
                             f"{t.pulley_radius_m!r} (the flipper pivots on the track pulley)")
        if f.length_m <= t.pulley_radius_m - f.tip_radius_m:
            raise ValueError(f"flippers.length_m={f.length_m!r} is too short for its pulleys")
        if t.gauge_m <= t.width_m or self.chassis.width_m > t.gauge_m - t.width_m:
            raise ValueError(f"chassis.width_m={self.chassis.width_m!r} does not fit between the tracks "
                             f"(gauge_m={t.gauge_m!r}, track width_m={t.width_m!r})")

    def _check_placement(self) -> None:
        """At the reference pose (on flat ground, flippers flat) the ground is at the track bottom,
        ``-tracks.pulley_radius_m`` (robot_mjcf: belt boxes and pulleys of that radius on the axle line;
        the flippers' pulleys are no larger): every part is above it, and the seat, passenger and
        battery are over the chassis (within its length, ``+-chassis.length_m / 2``)."""
        c, ground, half = self.chassis, -self.tracks.pulley_radius_m, self.chassis.length_m / 2
        over = [("seat.x_m", self.seat.x_m), ("passenger.com_x_m", self.passenger.com_x_m)]
        above = [(f"the chassis bottom (chassis.z_m={c.z_m!r} - height_m={c.height_m!r} / 2)", c.z_m - c.height_m / 2),
                 ("cameras.imu_z_m", self.cameras.imu_z_m)]
        if c.battery_kg > 0:
            over.append(("chassis.battery_x_m", c.battery_x_m))
            above.append(("chassis.battery_z_m", c.battery_z_m))
        for what, x in over:
            if abs(x) > half + 1e-12:
                raise ValueError(f"{what}={x!r} is off the chassis; allowed: within +-{half:g} "
                                 f"(chassis.length_m={c.length_m!r} / 2)")
        for what, z in above:
            if z < ground - 1e-12:
                raise ValueError(f"{what} is at {z:.6g} m, below the ground; allowed: >= {ground:g} (the track "
                                 "bottom, -tracks.pulley_radius_m)")
        pan_bottom, top = self.seat.z_m - 0.04, c.z_m + c.height_m / 2
        if pan_bottom < top - 1e-12:
            raise ValueError(f"seat.z_m={self.seat.z_m!r} puts the seat pan (0.04 m below it) inside the chassis; "
                             f"allowed: >= {top + 0.04:.6g} (chassis top z_m + height_m / 2 = {top:.6g}, plus 0.04)")

    # --- derived dimensions ---------------------------------------------------------------
    @property
    def chassis_height_m(self) -> float:
        """Axle-line height above flat ground at rest (the pulley radius and a 1 mm gap)."""
        return self.tracks.pulley_radius_m + 0.001

    @property
    def track_half_length_m(self) -> float:
        """From the chassis origin to the front end of the tracks."""
        return self.tracks.axle_spacing_m / 2 + self.tracks.pulley_radius_m

    @property
    def flipper_y_m(self) -> float:
        """Centre line of the flippers, outside the tracks with a 5 mm gap."""
        return self.tracks.gauge_m / 2 + self.tracks.width_m / 2 + 0.005 + self.flippers.width_m / 2

    @property
    def width_m(self) -> float:
        """Width over the flippers."""
        return round(2 * self.flipper_y_m + self.flippers.width_m, 9)

    @property
    def flipper_servos(self) -> tuple[FlipperServo, ...]:
        """The flipper servos its topology gives, in action order (:mod:`flipper_rl.sim.flipper_topology`)."""
        return flipper_servos(self.flippers.topology)

    @property
    def total_mass_kg(self) -> float:
        c = self.chassis
        return (c.mass_kg + c.battery_kg + self.seat.mass_kg + self.passenger.mass_kg
                + 2 * self.tracks.mass_kg + 2 * self.flippers.pair_mass_kg)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (what run configs and model cards record). The default topology (``"pairs"``) is
        left out, so that every robot's record and fingerprint is what it was before topologies existed."""
        data = dataclasses.asdict(self)
        if data["flippers"]["topology"] == "pairs":
            del data["flippers"]["topology"]
        return data

    def machine(self) -> dict[str, Any]:
        """:meth:`to_dict` less what is not the machine: the texts, the passenger's mass and range and the
        seat cushion (the cushion is what sits on the seat, as the passenger is: it changes the ride the
        passenger feels, not the machine a policy drives)."""
        data = self.to_dict()
        for key in ("name", "source"):
            data.pop(key)
        data["passenger"] = {k: v for k, v in data["passenger"].items() if k not in ("mass_kg", "range_kg")}
        data["seat"] = {k: v for k, v in data["seat"].items() if not k.startswith("cushion_")}
        return data

    def fingerprint(self) -> str:
        """Short hash of :meth:`machine`: two descriptions with the same fingerprint are the same machine
        (a policy trained on one runs on the other)."""
        return hashlib.sha256(json.dumps(self.machine(), sort_keys=True).encode()).hexdigest()[:12]

    def with_passenger(self, mass_kg: float, com_dx_m: float = 0.0, com_dz_m: float = 0.0) -> RobotDescription:
        """The same robot with another passenger (mass, and its centre of mass moved by dx, dz).

        Raises:
            ValueError: A mass outside the robot's ``passenger.range_kg``, or a centre of mass off its limits.
        """
        p = self.passenger
        new = dataclasses.replace(p, mass_kg=mass_kg, com_x_m=p.com_x_m + com_dx_m,
                                  com_above_seat_m=p.com_above_seat_m + com_dz_m)
        return dataclasses.replace(self, passenger=new)


def _required(key: str, cls: type, table: dict[str, Any]) -> list[str]:
    """The keys of ``[key]`` a file must state: those without a schema default, and those of every
    feature (:data:`FEATURES`) the table switches on."""
    needed = [f.name for f in dataclasses.fields(cls)
              if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    for switch, off, keys in FEATURES.get(key, ()):
        if table.get(switch, off) != off:
            needed += keys
    return needed


def from_dict(data: dict[str, Any], origin: str = "robot description") -> RobotDescription:
    """A description from nested plain data (a parsed TOML file), which must state every key.

    Raises:
        ValueError: Nothing in it, an unknown or missing table or key (naming it and the allowed ones), or
            a bad value; each naming ``origin``.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{origin}: expected a table of tables, got {show(data)}")
    allowed = ("name", "source", *SECTIONS)
    if not data:
        raise ValueError(f"{origin}: is empty (or only comments); a robot file states {', '.join(allowed)} "
                         "(flipper-rl robots --show b-free prints one)")
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise ValueError(f"{origin}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(allowed)}")
    missing = [k for k in allowed if k not in data]
    if missing:
        raise ValueError(f"{origin}: missing {', '.join(missing)}; every key and table is required "
                         "(flipper-rl robots --show b-free prints a complete file)")
    parts: dict[str, Any] = {"name": data["name"], "source": data["source"]}
    for key, cls in SECTIONS.items():
        table = data[key]
        if not isinstance(table, dict):
            raise ValueError(f"{origin}: [{key}] must be a table, got {show(table)}")
        names = [f.name for f in dataclasses.fields(cls)]
        bad = [k for k in table if k not in names]
        if bad:
            raise ValueError(f"{origin}: [{key}] has unknown key(s) {', '.join(map(repr, bad))}; allowed: "
                             f"{', '.join(names)}")
        absent = [k for k in _required(key, cls, table) if k not in table]
        if absent:
            raise ValueError(f"{origin}: [{key}] is missing {', '.join(absent)}; every key is required "
                             f"(allowed: {', '.join(names)})")
        try:
            parts[key] = cls(**table)
        except ValueError as exc:
            raise ValueError(f"{origin}: [{key}] {exc}") from None
    try:
        return RobotDescription(**parts)
    except ValueError as exc:  # a rule across tables: name the file too
        raise ValueError(f"{origin}: {exc}") from None


def read_toml(path: Path, origin: str) -> dict[str, Any]:
    """The parsed TOML file at ``path`` (a robot file, an import map), every failure one line naming ``origin``.

    Raises:
        ValueError: The file cannot be read, is not UTF-8 or is not valid TOML.
    """
    try:
        return tomllib.loads(Path(path).read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ValueError(f"{origin} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{origin} is not UTF-8 text (byte {exc.start}: {exc.reason}); allowed: a UTF-8 "
                         "TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{origin} is not valid TOML: {exc}") from None
