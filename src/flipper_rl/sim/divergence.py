"""Whether a simulation diverged: MuJoCo's own verdict, which its state alone no longer shows.

On a NaN, infinite or huge acceleration, position or velocity MuJoCo warns and resets the state to the
model's reference pose, so the state after that is finite again and not a continuation of the physics.
The env ends such an episode (``info["physics_failure"]``) and a robot file's load-time settle refuses it.
"""

from __future__ import annotations

import mujoco

_DIVERGED = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                                     mujoco.mjtWarning.mjWARN_BADQVEL))


def physics_failed(data: mujoco.MjData) -> bool:
    """Whether the simulation diverged since ``data`` was made: MuJoCo found a NaN, infinite or huge
    acceleration, position or velocity, warned, and reset the state to the model's reference pose (so the
    episode's state after that is not a continuation of its physics)."""
    # One read of the counters as plain ints: a struct view per warning cost a few us a step.
    number = data.warning.number.tolist()
    return any(number[w] > 0 for w in _DIVERGED)
