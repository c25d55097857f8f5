"""Flipper topologies: which flipper servos a robot has, what each is called and what it moves.

A robot description declares its topology (``[flippers] topology``, :data:`TOPOLOGIES`); everything that
counts or names flippers (the MJCF, the robot's handles, the action layout, proprioception, the
privileged state, the scripted controller, the export contract) reads :func:`flipper_servos` and
follows it, so no module assumes two.

- ``"pairs"`` (the default, the paper's): a front and a rear pair, each pair's left and right flipper
  on one through-axle, moving together: two servos.
- ``"four"``: the same four flippers, each on its own hinge with its own servo, in the order front-left,
  front-right, rear-left, rear-right. Each servo has the description's ``[servos]`` figures (a file
  states them per servo: for the same machine as a two-pair one, half a pair's torque, gain and
  damping), each flipper half of ``pair_mass_kg``.

A servo's ``name`` is its joint's, actuator's and angle sensor's stem (``front_flipper``, the names the
pairs always had; ``front_left_flipper``), and with ``_target`` appended its action component's name.
"""

from __future__ import annotations

from dataclasses import dataclass

SIDES = {"left": 1.0, "right": -1.0}
"""Each side's sign along the chassis' y axis (y points left)."""


@dataclass(frozen=True)
class FlipperServo:
    """One flipper servo and the flippers its hinge carries.

    Attributes:
        name: Joint, actuator and sensor name stem.
        end: ``"front"`` or ``"rear"``: which axle.
        sides: The flippers it moves: ``("left", "right")`` for a pair, one side for a single flipper.
        body: Name of the MJCF body of its flippers.
        label: What it is, in words (contracts and docs).
    """

    name: str
    end: str
    sides: tuple[str, ...]
    body: str
    label: str

    @property
    def side_sign(self) -> float:
        """+1 for a left flipper, -1 for a right one, 0 for a pair (both sides: no roll to act on)."""
        return SIDES[self.sides[0]] if len(self.sides) == 1 else 0.0


def _pair(end: str) -> FlipperServo:
    return FlipperServo(f"{end}_flipper", end, ("left", "right"), f"{end}_flippers", f"the {end} flipper pair")


def _single(end: str, side: str) -> FlipperServo:
    name = f"{end}_{side}_flipper"
    return FlipperServo(name, end, (side,), name, f"the {end}-{side} flipper")


TOPOLOGIES: dict[str, tuple[FlipperServo, ...]] = {
    "pairs": (_pair("front"), _pair("rear")),
    "four": tuple(_single(end, side) for end in ("front", "rear") for side in SIDES),
}
"""Each topology's servos, in the order of their action components."""
PAIR_NAMES = tuple(s.name for s in TOPOLOGIES["pairs"])
"""The two pairs' servo names: what every robot had before topologies existed."""


def flipper_servos(topology: str) -> tuple[FlipperServo, ...]:
    """The servos of ``topology`` (a key of :data:`TOPOLOGIES`), in action order.

    Raises:
        ValueError: An unknown topology, naming the allowed ones.
    """
    if topology not in TOPOLOGIES:
        raise ValueError(f"topology={topology!r}; allowed: {', '.join(map(repr, TOPOLOGIES))}")
    return TOPOLOGIES[topology]
