"""A requested passenger mass against the robot's declared range and a policy's trained range.

The env's ``passenger_kg`` keyword and the command line's ``--passenger-kg`` go through
:func:`check_passenger_kg`; ``allow_outside_range`` (``--allow-passenger-outside-range``) lets a
study run a mass outside them on purpose.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from flipper_rl.sim.robot_schema import Passenger, RobotDescription
from flipper_rl.validation import check_number, field_bounds, show

PASSENGER_KG = field_bounds(next(f for f in dataclasses.fields(Passenger) if f.name == "mass_kg"))
"""The passenger masses any robot file or env may name at all (kg): the bounds of ``passenger.mass_kg``."""


def check_passenger_kg(robot: RobotDescription, mass_kg: Any, trained_range_kg: tuple[float, float] | None = None,
                       allow_outside_range: bool = False, name: str = "passenger_kg") -> float:
    """A requested passenger mass (the env's ``passenger_kg``, ``--passenger-kg``) within the robot's
    declared ``passenger.range_kg`` and, for a learned policy, within the range it was trained on.

    Args:
        robot: The robot it rides.
        mass_kg: The mass asked for.
        trained_range_kg: The policy's trained passenger range (low, high), or None (no policy, or none
            recorded).
        allow_outside_range: Accept a mass outside either range (it must still be within
            :data:`PASSENGER_KG`): ``--allow-passenger-outside-range``.
        name: The parameter's name in the message.

    Raises:
        ValueError: A bad number, or a mass outside a range (naming it, unless ``allow_outside_range``).
    """
    mass = check_number(name, mass_kg, **{k: v for k, v in PASSENGER_KG.items() if k in ("ge", "gt", "le", "lt")})
    ranges = [(f"robot {robot.name!r}'s passenger.range_kg", robot.passenger.range_kg)]
    if trained_range_kg is not None:
        ranges.append(("the passenger range the policy was trained on", tuple(trained_range_kg)))
    for what, (lo, hi) in ranges:
        if not lo <= mass <= hi and not allow_outside_range:
            raise ValueError(f"{name}={show(mass_kg)} is outside {what} ({lo:g}-{hi:g} kg); allowed: a mass within "
                             "it, or allow_outside_range=True (--allow-passenger-outside-range)")
    return mass
