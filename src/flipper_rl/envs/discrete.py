"""Env wrappers: the paper's future-work discrete flipper actions.

Paolo, Tai & Liu (2017) list "discrete increment/decrement actions" as future work (as the
AT-D3QN of Pan et al. 2023 uses on a similar robot). :class:`DiscreteFlipperActions` turns the
env's continuous flipper targets into 3 x 3 = 9 actions: each pair goes down, holds or goes up
by ``step_deg`` per control step.
"""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flipper_rl.sim.robot import FLIPPER_LIMIT_RAD
from flipper_rl.validation import check_number

MOVES = tuple(itertools.product((-1, 0, 1), repeat=2))
"""Action index -> (front, rear) move: -1 down, 0 hold, +1 up. Index 4 holds both."""
HOLD = MOVES.index((0, 0))
MAX_STEP_DEG = 90.0
"""Largest step: the servos' whole half range in one control step."""


def make_discrete_env(step_deg: float = 10.0, **env_kwargs) -> DiscreteFlipperActions:
    """``flipper_rl/FlipperStairsDiscrete-v0``: the flipper env (any of its keywords) with discrete moves."""
    from flipper_rl.envs.flipper import FlipperStairsEnv

    return DiscreteFlipperActions(FlipperStairsEnv(**env_kwargs), step_deg=step_deg)


class DiscreteFlipperActions(gym.Wrapper):
    """``Discrete(9)`` actions that move each flipper pair's target by -step, 0 or +step.

    The targets start at 0 (flippers level) at every reset and are clipped to the servo range
    (-90..+90 deg). ``info["flipper_targets_deg"]`` reports them after each step. The servos
    move at most about 57 deg/s (14 deg per 0.25 s step), so a step above that only sets a
    target the flipper reaches over several steps.

    Args:
        env: A flipper env (``Box(-1, 1, (2,))`` actions: targets / 90 deg).
        step_deg: Change of a target per action, in (0, 90] deg.

    Raises:
        ValueError: A step outside that range, or an env with other actions.
    """

    def __init__(self, env: gym.Env, step_deg: float = 10.0) -> None:
        super().__init__(env)
        space = env.action_space
        if not (isinstance(space, spaces.Box) and space.shape == (2,)):
            raise ValueError(f"DiscreteFlipperActions wraps a flipper env with Box (2,) actions, not {space}")
        self.step_deg = check_number("step_deg", step_deg, gt=0.0, le=MAX_STEP_DEG)
        self.action_space = spaces.Discrete(len(MOVES))
        self._targets = np.zeros(2)

    @property
    def targets_deg(self) -> np.ndarray:
        """Current (front, rear) flipper targets (deg)."""
        return self._targets.copy()

    def reset(self, **kwargs) -> tuple[Any, dict]:
        self._targets = np.zeros(2)
        return self.env.reset(**kwargs)

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r}; allowed: a whole number 0-{len(MOVES) - 1} (front, rear moves "
                             f"{MOVES})")
        limit_deg = np.degrees(FLIPPER_LIMIT_RAD)
        self._targets = np.clip(self._targets + self.step_deg * np.asarray(MOVES[int(action)]), -limit_deg, limit_deg)
        obs, reward, terminated, truncated, info = self.env.step((self._targets / limit_deg).astype(np.float32))
        info["flipper_targets_deg"] = self._targets.copy()
        return obs, reward, terminated, truncated, info
