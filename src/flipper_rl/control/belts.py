"""Playing the chair's belt driver from outside the env: what a guard or a runtime that stops, slows or
reverses the belts does to the simulated chair.

The env sets the belts itself only where its layout has the speed lever (each step, after the episode's
action delay, at the chair's belt speed times the lever's fraction); otherwise they run at the chair's belt
speed from the reset on. :class:`BeltDriver` changes the chair's belt speed only on the steps whose scale
differs from the last one, so that an episode in which nothing ever overrides the belts is the very
episode it is without the wrapper (the lever's delay included).
"""

from __future__ import annotations

import numpy as np


class BeltDriver:
    """The belts at a scale of the chair's own speed, for one episode (module docstring).

    Args:
        env: The unwrapped env, at the first step of an episode (its belt speed is the nominal one).
    """

    def __init__(self, env) -> None:
        self.nominal_mps = float(env.chair.belt_mps)
        self.scale = 1.0

    def drive(self, env, scale: float, action: np.ndarray) -> None:
        """Run the belts at ``scale`` (1: as the policy drives them, 0: stopped, < 0: backwards) from this
        step on. Where the layout has the speed lever and ``scale`` is not 1, the lever in ``action`` (the
        array the env will be given, changed in place) is set to full so that it does not scale the override."""
        speed = env.layout.speed_index
        if scale != 1.0 and speed is not None:
            action[speed] = 1.0
        if scale == self.scale:
            return
        self.scale = float(scale)
        env.chair.belt_mps = self.nominal_mps * self.scale
        if speed is None:  # the env never sets them itself: the belt driver does, now
            env.robot.set_belt_speed(env.chair.belt_mps)
