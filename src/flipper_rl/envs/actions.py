"""The env's action layout: the flipper targets, and the levers real chairs add when asked.

``actions=("flippers",)`` (the default) gives ``Box(-1, 1, (n,))``: one target / the servo limit per
flipper servo of the robot's topology (:mod:`flipper_rl.sim.flipper_topology`): front and rear pair on
the paper's two-pair robots, front-left, front-right, rear-left, rear-right on four-flipper ones
(:attr:`ActionLayout.names`). Extras, appended in this order when named:

- ``"seat"``: the seat's pitch target / its limit (positive = front of the seat down, the sense that
  levels it while climbing); robots whose seat pitches only. Without it such a robot's seat levels
  itself (the chair's own loop, as real chairs do) unless ``seat_levelling=False``.
- ``"speed"``: belt speed, -1..1 mapped linearly to ``MIN_SPEED_FRACTION``..1 of the env's belt speed
  (a chair slows down at the crest; it never stops entirely, so an episode cannot stall by choice).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from flipper_rl.sim.flipper_topology import PAIR_NAMES
from flipper_rl.validation import show

ACTION_GROUPS = ("flippers", "seat", "speed")
"""Names ``actions`` accepts, in the order their components appear in an action."""
MIN_SPEED_FRACTION = 0.25
"""Slowest belt speed the speed action can ask for, as a fraction of the env's ``belt_speed_mps``."""


@dataclass(frozen=True)
class ActionLayout:
    """Which components an action has, and where each lives in the vector.

    Attributes:
        groups: The levers, :data:`ACTION_GROUPS` in order.
        flippers: The flipper servos' names, the first components (the robot's
            :attr:`~flipper_rl.sim.robot_schema.RobotDescription.flipper_servos`).
    """

    groups: tuple[str, ...]
    flippers: tuple[str, ...] = PAIR_NAMES

    @property
    def n_flippers(self) -> int:
        """How many flipper components come first."""
        return len(self.flippers)

    @property
    def size(self) -> int:
        return self.n_flippers + ("seat" in self.groups) + ("speed" in self.groups)

    @property
    def seat_index(self) -> int | None:
        return self.n_flippers if "seat" in self.groups else None

    @property
    def speed_index(self) -> int | None:
        return (self.n_flippers + ("seat" in self.groups)) if "speed" in self.groups else None

    @property
    def names(self) -> tuple[str, ...]:
        """Every component's name: ``<servo>_target`` for the flippers, then ``seat_pitch_target``, ``belt_speed``."""
        extras = {"seat": "seat_pitch_target", "speed": "belt_speed"}
        return (*(f"{n}_target" for n in self.flippers), *(extras[g] for g in self.groups[1:]))

    def space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (self.size,), np.float32)

    def speed_fraction(self, act: np.ndarray) -> float:
        """The belt-speed fraction an action asks for (1 without the speed action)."""
        i = self.speed_index
        if i is None:
            return 1.0
        return MIN_SPEED_FRACTION + (1.0 - MIN_SPEED_FRACTION) * (float(act[i]) + 1.0) / 2.0


def check_actions(actions: Any, seat_pitches: bool, flippers: tuple[str, ...] = PAIR_NAMES) -> ActionLayout:
    """The action layout for ``actions`` (a tuple of :data:`ACTION_GROUPS` names starting with
    ``"flippers"``), on a robot whose seat pitches (``seat_pitches``) or not, with the flipper servos
    ``flippers`` (their names).

    Raises:
        ValueError: Not a tuple or list of known names, ``"flippers"`` missing or not first, a
            repeated name, or ``"seat"`` on a robot with a fixed seat.
    """
    if isinstance(actions, str) or not isinstance(actions, (tuple, list)):
        raise ValueError(f"actions={show(actions)} must be a tuple of names from {', '.join(ACTION_GROUPS)}, "
                         "starting with 'flippers'")
    groups = tuple(actions)
    unknown = [a for a in groups if a not in ACTION_GROUPS]
    if unknown or not groups or groups[0] != "flippers" or len(set(groups)) != len(groups):
        raise ValueError(f"actions={show(actions)}; allowed: 'flippers' first, then any of 'seat', 'speed' "
                         "once each")
    if "seat" in groups and not seat_pitches:
        raise ValueError("actions includes 'seat' but this robot's seat is fixed (seat.mechanism = 'fixed'); "
                         "use a robot with mechanism = 'pitch' (e.g. robot='tracked-chair')")
    ordered = tuple(g for g in ACTION_GROUPS if g in groups)
    return ActionLayout(ordered, tuple(flippers))


def check_action(action: Any, size: int = 2, n_flippers: int = 2) -> np.ndarray:
    """A step's ``action`` as float64, clipped to [-1, 1].

    Raises:
        ValueError: An action of another shape than (size,), or with NaN or infinity.
    """
    act = np.asarray(action, dtype=np.float64)
    if act.shape != (size,):
        flippers = "(front, rear)" if n_flippers == 2 else f"({n_flippers} flipper targets)"
        what = flippers if size == n_flippers else f"{flippers[:-1]}, then the extra actions)"
        raise ValueError(f"action has shape {act.shape}; expected ({size},) = {what} in [-1, 1]")
    if not np.isfinite(act).all():
        raise ValueError(f"action {show(action)} contains NaN or infinity; expected finite values in [-1, 1]")
    return np.minimum(np.maximum(act, -1.0), 1.0)  # np.clip's arithmetic, without its Python wrappers
