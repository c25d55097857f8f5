"""Contact forces in their contact frames for many contacts at once, as ``mujoco.mj_contactForce`` gives them.

:mod:`flipper_rl.sim.stability` reads the forces of a robot's ground contacts every control step; one
``mj_contactForce`` call per contact from Python costs more than the rest of the contact handling.
"""

from __future__ import annotations

import mujoco
import numpy as np

_ELLIPTIC = int(mujoco.mjtCone.mjCONE_ELLIPTIC)
_COLS = np.arange(3)


def contact_forces(model: mujoco.MjModel, data: mujoco.MjData, ids: np.ndarray) -> np.ndarray:
    """(k, 3): normal and the two tangential forces of the contacts ``ids`` (of ``data.contact``), in
    their contact frames, as ``mj_contactForce`` gives them (its first three entries), bit for bit.

    With an elliptic cone and every contact of dimension >= 3 holding constraint rows, that function
    copies the rows' forces (``efc_force``): one gather does the same for all of them at once.
    Otherwise (a pyramidal cone's decoding, a frictionless contact's zeros, a contact without rows)
    it is asked per contact.
    """
    contact = data.contact
    address = contact.efc_address[ids]
    # min() of the plain ints: a numpy reduction of a few entries costs ~1 us each
    if (model.opt.cone == _ELLIPTIC and len(ids) and min(address.tolist()) >= 0
            and min(contact.dim[ids].tolist()) >= 3):
        return data.efc_force[address[:, None] + _COLS]
    return _asked(model, data, ids.tolist())


def _asked(model: mujoco.MjModel, data: mujoco.MjData, ids: list[int]) -> np.ndarray:
    """:func:`contact_forces` by one ``mj_contactForce`` call per contact."""
    buf, rows = np.zeros(6), []
    for i in ids:
        mujoco.mj_contactForce(model, data, i, buf)
        rows.append(buf[:3].tolist())  # cheaper than a row view of a (k, 6) array per contact
    return np.array(rows).reshape(-1, 3)


def pushing_on_robot(model: mujoco.MjModel, data: mujoco.MjData, robot_geom: list[bool]
                     ) -> tuple[list[int], list[list[float]]]:
    """The contacts between the robot and anything else that push, and the force each exerts on the robot.

    Args:
        model: The model.
        data: Its state, after ``mj_step`` or ``mj_forward``.
        robot_geom: Per geom id whether it is the robot's, and one more entry, False, for the geom id -1
            (a flex side) to read.

    Returns:
        The contacts' indices in ``data.contact`` (in its order) and, per contact, the force on the robot
        in the contact frame (normal, then the two tangents: :func:`contact_forces`' rows, negated where
        the robot is the contact's geom1), as plain lists.

    The same floats as selecting with numpy and multiplying :func:`contact_forces`' rows by -1 or +1
    (``tests/test_stability_fast.py``), on plain lists: a step has a handful of contacts, and each numpy
    call on arrays that small costs more than its arithmetic.
    """
    contact = data.contact
    pairs = []  # (contact, whether the robot is its geom2) of each robot-other contact
    for i, (g1, g2) in enumerate(contact.geom.tolist()):
        on2 = robot_geom[g2]
        if robot_geom[g1] is not on2:
            pairs.append((i, on2))
    if not pairs:
        return [], []
    ids = [i for i, _ in pairs]
    rows = None
    if model.opt.cone == _ELLIPTIC:
        address, dim = contact.efc_address.tolist(), contact.dim.tolist()
        at = [address[i] for i in ids]
        if min(at) >= 0 and min(dim[i] for i in ids) >= 3:
            # what mj_contactForce copies under an elliptic cone: the contact's first three efc rows
            force = data.efc_force.tolist()
            rows = [force[a:a + 3] for a in at]
    if rows is None:
        rows = _asked(model, data, ids).tolist()
    kept, on_robot = [], []
    for (i, on2), row in zip(pairs, rows, strict=True):
        if row[0] > 0:  # found within a margin but not pushing: no support
            kept.append(i)
            # mj_contactForce gives the force in the contact frame (rows: normal from geom1 to geom2,
            # then the tangents) as exerted on geom2: a positive normal pushes geom2 away from geom1.
            # On a robot that is geom1 it acts the other way (times -1.0, as the numpy product was).
            on_robot.append(row if on2 else [-1.0 * f for f in row])
    return kept, on_robot


def net_force(forces: list[list[float]], frames: list[list[float]]) -> list[float]:
    """The sum of contact forces in the world frame: ``forces[k]`` (normal, tangent, tangent) along the rows
    of ``frames[k]`` (a contact frame, row-major 3 x 3 as ``MjContact.frame``).

    The same floats as ``np.einsum("kj,kji->i", forces, frames)`` (``tests/test_stability_fast.py``):
    numpy sums that contraction contact by contact and row by row into a zeroed output, one rounding per
    product and one per sum, which this loop repeats on plain floats without the call's cost (a few us on
    a handful of contacts).
    """
    fx = fy = fz = 0.0
    for (a, b, c), (n0, n1, n2, s0, s1, s2, t0, t1, t2) in zip(forces, frames, strict=True):
        fx += a * n0
        fy += a * n1
        fz += a * n2
        fx += b * s0
        fy += b * s1
        fz += b * s2
        fx += c * t0
        fy += c * t1
        fz += c * t2
    return [fx, fy, fz]
