"""Tip-over stability: the force-angle measure of Papadopoulos and Rey (ICRA 1996).

For each tip-over axis of the support polygon (an edge of the convex hull of the
ground contacts) the measure is the angle between the net force through the centre
of mass and the shortest line from the centre of mass to that axis, both seen along
the axis. It is positive while the force's line of action passes inside the polygon
on that edge's side, zero on the edge and negative past it; the robot's margin is the
smallest over all axes. Unlike a plain centre-of-mass-over-polygon test it shrinks
as the centre of mass rises (a tall robot tips sooner) and, with the *dynamic* force
``m*g - m*a_com``, it sees a hard brake or a bump coming before the centre of mass
has moved.

Angles are in radians. :func:`force_angle_margin_rad` (:mod:`flipper_rl.sim.force_angle`) is pure numpy;
:class:`StabilityMeter` reads the contacts of a MuJoCo model.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from flipper_rl.sim.contact_forces import net_force, pushing_on_robot
from flipper_rl.sim.force_angle import _margin_on, _support_tol, force_angle_margin_rad
from flipper_rl.validation import check_instance, show

__all__ = ["StabilityMeter", "StabilityReading", "force_angle_margin_rad"]

@dataclass(frozen=True)
class StabilityReading:
    """One stability measurement of the robot.

    Attributes:
        dynamic_rad: Force-angle margin (rad) with the net non-support force ``m*g - m*a_com``
            (from the contact forces); NaN without ground contact.
        static_rad: Force-angle margin (rad) with gravity alone, ``m*g``; NaN without ground contact.
        n_contacts: Number of pushing ground contacts, the points whose hull is the support polygon.
    """

    dynamic_rad: float
    static_rad: float
    n_contacts: int


class StabilityMeter:
    """Force-angle stability of the subtree of one body (the robot) in a MuJoCo model.

    Robot geoms are those of the bodies in the subtree of ``root_body``; a ground contact is one
    between a robot geom and any other geom (floor, stairs, walls) whose normal force is > 0, so
    contacts found within a geom margin that do not push are left out.

    Read it after ``mj_step`` or ``mj_forward``: the contacts, their forces and ``subtree_com``
    all belong to the state at the start of the last step, so they agree with one another.
    """

    def __init__(self, model: mujoco.MjModel, root_body: str = "chassis"):
        """Pre-computes which geoms belong to the robot.

        Args:
            model: The compiled model.
            root_body: Name of the robot's root body (its subtree is the robot); not the world.

        Raises:
            ValueError: If ``model`` is not an ``MjModel`` or ``root_body`` names no body but the world.
        """
        self.model = check_instance("model", model, mujoco.MjModel)
        names = [model.body(i).name for i in range(1, model.nbody)]
        if not isinstance(root_body, str) or root_body not in names:
            raise ValueError(f"root_body={show(root_body)} is not a body of the model but the world; allowed: "
                             + show(", ".join(repr(n) for n in names), 300))
        self.root_id = int(model.body(root_body).id)
        # MuJoCo numbers every body after its parent, so one pass in id order finds the subtree.
        in_subtree = np.zeros(model.nbody, dtype=bool)
        for b in range(model.nbody):
            in_subtree[b] = b == self.root_id or (b > 0 and in_subtree[model.body_parentid[b]])
        # One more entry, False: a contact's geom -1 (a flex side, not a geom) reads it.
        self._robot_geom = np.append(in_subtree[model.geom_bodyid], False).tolist()
        self.mass_kg = float(model.body_subtreemass[self.root_id])
        self._checked: mujoco.MjData | None = None

    def measure(self, data: mujoco.MjData) -> StabilityReading:
        """The static and dynamic margins of the robot in ``data``'s present contacts.

        Args:
            data: The state, after ``mj_step`` or ``mj_forward`` (contacts and their forces).

        Returns:
            Both margins (rad) and the number of ground contacts; NaN margins without any.

        Raises:
            ValueError: If ``data`` is not an ``MjData`` of this meter's model.
        """
        if data is not self._checked:  # once per MjData (an env makes one per episode), not per step
            check_instance("data", data, mujoco.MjData)
            if data.geom_xpos.shape[0] != self.model.ngeom:
                raise ValueError(f"data has {data.geom_xpos.shape[0]} geoms, the meter's model "
                                 f"{self.model.ngeom}; allowed: an MjData of the meter's model")
            self._checked = data
        nan = float("nan")
        if data.ncon == 0:
            return StabilityReading(nan, nan, 0)
        kept, on_robot = pushing_on_robot(self.model, data, self._robot_geom)
        if not kept:
            return StabilityReading(nan, nan, 0)
        contact = data.contact
        frame, pos = contact.frame.tolist(), contact.pos.tolist()
        f_contact = net_force(on_robot, [frame[i] for i in kept])
        # Coincident contacts (a belt's corner and its pulley's) are one point to the hull: fewer
        # points for its Python loop, the same polygon. Relative to the centre of mass on plain floats:
        # the differences numpy's ``points - com`` takes.
        com = data.subtree_com[self.root_id].tolist()
        cx, cy, cz = com
        rows = [[x - cx, y - cy, z - cz] for x, y, z in dict.fromkeys(tuple(pos[i]) for i in kept)]
        tol = _support_tol(rows, com)
        # Scaled to order 1 as force_angle_margin_rad does (on plain floats: the same quotients as
        # numpy's, without its per-call cost); the inputs are MuJoCo's, already finite.
        weight = [self.mass_kg * g for g in self.model.opt.gravity.tolist()]
        peak = max(max(weight), -min(weight))
        static = _margin_on(rows, tol, [w / peak for w in weight]) if peak else nan
        # Newton: m*a = m*g + F_contact, so P&R's net non-support force m*g - m*a is -F_contact.
        peak = max(max(f_contact), -min(f_contact))
        dynamic = _margin_on(rows, tol, [-f / peak for f in f_contact]) if peak else nan
        return StabilityReading(dynamic, static, len(kept))
