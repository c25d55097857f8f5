"""The parts of a robot description (:mod:`flipper_rl.sim.robot_description`): one range-checked,
frozen dataclass per table of a robot file. Lengths in metres, masses in kilograms, in the chassis
frame (x forward, z up, origin on the track axle line).

Every field is required, but for the few that belong to an optional feature (a battery, a pitching
seat, a seat cushion): those have their schema default here, written where the field is, and a file
may leave them out while the feature is off (:data:`FEATURES`). ``[flippers] topology`` is such a switch
(off: ``"pairs"``, what every robot file meant before topologies existed).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from flipper_rl.validation import bounds, validate_fields

FEATURES: dict[str, tuple[tuple[str, Any, tuple[str, ...]], ...]] = {
    "chassis": (("battery_kg", 0.0, ("battery_x_m", "battery_z_m")),),
    "flippers": (("topology", "pairs", ()),),  # four independent flippers need no other key
    "seat": (("mechanism", "fixed", ("pitch_limit_deg", "servo_torque_nm", "servo_speed_rad_s")),
             ("cushion_hz", 0.0, ("cushion_damping_ratio",))),
}
"""Optional features, by table: (switch key, its value when the feature is off, the keys the feature
needs). With the switch at its off value the needed keys may be left out (they keep their schema
default, unused); with it on, they are required like every other key."""


def number(lo: float, hi: float, *, open_lo: bool = False, open_hi: bool = False,
           default: float | Any = dataclasses.MISSING) -> Any:
    """A number field within ``[lo, hi]`` (open at an end where told), as
    :func:`~flipper_rl.validation.bounds`; required unless ``default`` is given (only the fields of
    :data:`FEATURES` have one)."""
    limits = {"gt" if open_lo else "ge": lo, "lt" if open_hi else "le": hi}
    return field(default=default, metadata=bounds(**limits))


def _checked(cls):
    """Frozen dataclass whose fields are checked against their bounds on construction, then against
    the class's own ``_rules`` (rules between its fields), if it has them."""
    def post_init(self) -> None:
        validate_fields(self)
        getattr(self, "_rules", lambda: None)()

    cls.__post_init__ = post_init
    return dataclass(frozen=True)(cls)


@_checked
class Tracks:
    """The two main tracks: belts around a front and a rear pulley on the chassis axles.

    Attributes:
        axle_spacing_m: Distance between the front and rear axles.
        pulley_radius_m: Radius of the track pulleys (also the axle height above flat ground).
        width_m: Width of each track.
        gauge_m: Distance between the two tracks' centre lines.
        mass_kg: Mass of one track (belt and pulleys).
    """

    axle_spacing_m: float = number(0.3, 1.5)
    pulley_radius_m: float = number(0.04, 0.25)
    width_m: float = number(0.04, 0.3)
    gauge_m: float = number(0.3, 1.0)
    # a body's mass from 10 g, as a flipper pair's: MuJoCo refuses a moving body under 1e-15 kg, and a
    # description that merely said > 0 let 1e-309 kg through to that error (the chassis' and seat's alike)
    mass_kg: float = number(0.01, 100)


@_checked
class Flippers:
    """The four flippers on the track axles, left and right of the front and the rear one.

    Attributes:
        length_m: Pivot-to-tip length.
        tip_radius_m: Radius of the tip pulley (the pivot pulley is the track's).
        width_m: Width of each flipper.
        pair_mass_kg: Mass of one pair (left and right).
        topology: ``"pairs"`` (a pair moves together, one servo each: the paper's) or ``"four"`` (a servo
            per flipper); :mod:`flipper_rl.sim.flipper_topology`. Optional: a file without it has pairs.
    """

    length_m: float = number(0.1, 0.8)
    tip_radius_m: float = number(0.02, 0.2)
    width_m: float = number(0.03, 0.2)
    pair_mass_kg: float = number(0.01, 100)
    topology: Literal["pairs", "four"] = "pairs"


@_checked
class Chassis:
    """The body shell between the tracks (a box) and what it carries.

    Attributes:
        length_m: Box length. width_m: Box width. height_m: Box height.
        z_m: Height of the box centre above the axle line.
        mass_kg: Shell, frame and electronics.
        battery_kg: Battery pack, a point mass at (``battery_x_m``, 0, ``battery_z_m``); 0 = none.
    """

    length_m: float = number(0.2, 2.0)
    width_m: float = number(0.1, 1.0)
    height_m: float = number(0.02, 1.0)
    z_m: float = number(-0.2, 1.0)
    mass_kg: float = number(0.01, 500)
    battery_kg: float = number(0, 200, default=0.0)
    battery_x_m: float = number(-0.8, 0.8, default=0.0)
    battery_z_m: float = number(-0.2, 1.0, default=0.05)


@_checked
class Seat:
    """The seat frame, on a post above the chassis.

    Attributes:
        x_m: Seat centre along x. z_m: Height of the seat pan's centre above the axle line.
        mass_kg: Seat pan, post and backrest.
        mechanism: ``"fixed"`` or ``"pitch"``: a servo pitches the seat about a sideways axis at
            the pan's underside, to keep the passenger level (real stair-climbing chairs do).
        pitch_limit_deg: Seat pitch range, +- (``"pitch"`` only).
        servo_torque_nm: Seat servo torque limit. servo_speed_rad_s: its no-load speed.
        cushion_hz: The seat cushion as a vertical spring-damper between pan and passenger, given by the
            seated body's resonance on it (0: rigid, the passenger welded to the pan). Seated people
            resonate vertically at about 4-6 Hz (ISO 5982:2001, Griffin 1990); 4.5 Hz is typical.
        cushion_damping_ratio: Its damping ratio (0.3-0.5 for a seated person on foam).
    """

    x_m: float = number(-0.8, 0.8)
    z_m: float = number(0.15, 1.5)
    mass_kg: float = number(0.01, 100)
    mechanism: Literal["fixed", "pitch"]
    pitch_limit_deg: float = number(1, 45, default=30.0)
    servo_torque_nm: float = number(0, 1e5, open_lo=True, default=1500.0)
    servo_speed_rad_s: float = number(0.01, 10, default=0.5)
    cushion_hz: float = number(0, 20, default=0.0)
    cushion_damping_ratio: float = number(0, 2, default=0.4)


@_checked
class Passenger:
    """The person on the seat, one rigid body (a box for its inertia).

    Attributes:
        mass_kg: Body mass. Wheelchair users weigh about 40-120 kg; the paper-era payload is 22 kg.
        com_x_m: Centre of mass along x (chassis frame, with the seat level).
        com_above_seat_m: Centre of mass above the seat pan's top.
        range_kg: The passenger masses this robot is declared for (model cards quote it).
    """

    mass_kg: float = number(0.1, 200)
    com_x_m: float = number(-0.8, 0.8)
    com_above_seat_m: float = number(0.0, 1.0)
    range_kg: tuple[float, ...] = field(metadata=bounds(ge=0.1, le=200, min_len=2, max_len=2))

    def _rules(self) -> None:
        lo, hi = self.range_kg
        if lo > hi:
            raise ValueError(f"range_kg={self.range_kg!r}; allowed: low <= high")
        if not lo <= self.mass_kg <= hi:
            raise ValueError(f"mass_kg={self.mass_kg!r} is outside this robot's range_kg={self.range_kg!r}; "
                             "allowed: a mass within it (widen range_kg if the robot carries it)")


@_checked
class Servos:
    """The flipper servos (one per pair, or one per flipper: ``flippers.topology``): position control with
    a torque limit and a speed limit, the same figures for every servo.

    Attributes:
        kp_nm_per_rad: Position gain. torque_nm: Torque limit per servo.
        damping_nms_per_rad: Joint damping (a geared drive's back-EMF): no-load speed = torque / damping.
        armature: Reflected rotor inertia (kg m^2). limit_deg: Joint range +-.
    """

    kp_nm_per_rad: float = number(0, 1e6, open_lo=True)
    torque_nm: float = number(0, 1e5, open_lo=True)
    damping_nms_per_rad: float = number(0, 1e5, open_lo=True)
    armature: float = number(0, 100)
    limit_deg: float = number(10, 90)


@_checked
class Cameras:
    """The two depth cameras, front and back, mirrored.

    Attributes:
        x_m: Distance ahead of (and behind) the chassis centre. z_m: Height above the axle line.
        tilt_deg: Downward tilt. fovy_deg: Vertical field of view. imu_z_m: IMU height above the axles.
    """

    x_m: float = number(0.0, 1.5)
    z_m: float = number(0.0, 2.0)
    tilt_deg: float = number(0, 60)
    fovy_deg: float = number(10, 120, open_lo=True, open_hi=True)
    imu_z_m: float = number(-0.2, 1.0)
