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
    buf, rows = np.zeros(6), []
    for i in ids.tolist():
        mujoco.mj_contactForce(model, data, i, buf)
        rows.append(buf[:3].tolist())  # cheaper than a row view of a (k, 6) array per contact
    return np.array(rows).reshape(-1, 3)
