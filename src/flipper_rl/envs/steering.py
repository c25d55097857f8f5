"""Who steers the chair: nobody, or a driver who keeps it on the terrain's centre line.

The belts of every robot here run at one speed, so nothing steers: a heading error (the start's jitter,
or the yaw a flight's nosings give a chair that climbs them slightly askew) carries the chair sideways
by tan(yaw) per metre. On the 1.6 m wide mixed courses that is how most of the passenger chair's
sideways tip-overs happen: it drives off the course's side edge 8-10 m in, 0.55-0.6 m off the centre
line, with its flippers doing nothing wrong (measured on the ``carry`` matrix's mixed courses,
docs/carry.md). A chair carrying a person is steered by that person or an attendant at its joystick.

``"centre-line"`` models that driver: a pure-pursuit law on the true lateral offset and heading (what
the driver sees; the flipper controller still reads only its sensors), turning by running the left
and right belts at (1 - turn) and (1 + turn) of the commanded speed (skid steering,
:meth:`flipper_rl.sim.robot.RobotHandles.set_belt_speed`). It aims at the point on the centre line
``LOOKAHEAD_M`` ahead and turns at ``GAIN`` per radian of heading error, at most ``MAX_TURN``.
"""

from __future__ import annotations

import math

STEERING = ("none", "centre-line")
"""The ``steering`` env keyword's values."""
LOOKAHEAD_M = 1.0
"""How far ahead on the centre line the driver aims (m)."""
GAIN = 1.5
"""Turn per radian of heading error."""
MAX_TURN = 0.3
"""The largest turn: one side's belts at 0.7 of the speed, the other's at 1.3."""


def centre_line_turn(y_m: float, yaw_rad: float) -> float:
    """The driver's turn (> 0: to the left, counter-clockwise from above) for a chair ``y_m`` left of the
    centre line heading ``yaw_rad`` from the course's direction (+x)."""
    error = -math.atan2(y_m, LOOKAHEAD_M) - yaw_rad
    error = math.atan2(math.sin(error), math.cos(error))  # wrapped to (-pi, pi]
    return max(-MAX_TURN, min(MAX_TURN, GAIN * error))
