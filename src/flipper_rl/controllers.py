"""Reference controllers: baselines that bound what a learned policy should do.

A controller is any object with ``reset(seed)`` and ``act(obs, env) -> action``.
``env`` is the unwrapped :class:`FlipperStairsEnv`; only ``scripted`` reads its
ground truth (``env.true_state()``), which no learned policy ever sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flipper_rl.robot import FLIPPER_LIMIT_RAD, TRACK_HALF_LENGTH_M


def _action(front_rad: float, rear_rad: float) -> np.ndarray:
    return np.clip(np.array([front_rad, rear_rad]) / FLIPPER_LIMIT_RAD, -1.0, 1.0).astype(np.float32)


class ConstantController:
    """Holds both flipper pairs at fixed angles."""

    def __init__(self, front_deg: float, rear_deg: float):
        self.action = _action(math.radians(front_deg), math.radians(rear_deg))

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs, env) -> np.ndarray:
        return self.action.copy()


class RandomController:
    """Uniform random flipper targets, seeded."""

    def __init__(self, seed: int | None = None):
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, obs, env) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, size=2).astype(np.float32)


@dataclass
class ScriptedController:
    """Phase logic on the true pose and the known stair geometry.

    Phases, by where the ends of the tracks are relative to the flight:

    1. approach: front flippers raised (``approach_deg``) to catch the first nosing;
    2. mounting (rear of the tracks still on the floor): front flippers laid along
       the flight's slope; rear flippers pushed down just enough to keep the
       pitch ``mount_margin_deg`` under the slope, which keeps the chassis on
       the nosings instead of propped nose-up on its rear flippers;
    3. climbing: front flat, rear slightly down (``climb_rear_deg``): level
       flippers prop the chassis a few degrees steeper than the flight and it
       slips at low friction; raised ones let it tip over backwards;
    4. top edge: front flippers pointed down ``crest_deg`` below the horizon so the
       chassis tips onto the landing gently.

    Attributes:
        approach_deg: Front flipper angle on the approach.
        mount_margin_deg: Pitch margin below the slope kept while mounting.
        climb_rear_deg: Rear flipper angle on the flight.
        crest_deg: Front flipper angle below the horizon at the top edge.
    """

    approach_deg: float = 30.0
    mount_margin_deg: float = 10.0
    climb_rear_deg: float = -10.0
    crest_deg: float = 50.0

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs, env) -> np.ndarray:
        state = env.true_state()
        stairs, pitch = state["stairs"], state["pitch_rad"]
        x = state["position_m"][0]
        reach = TRACK_HALF_LENGTH_M * math.cos(pitch)
        x_front, x_rear = x + reach, x - reach
        slope = math.atan2(stairs.rise_m, stairs.tread_m)
        if x_rear < stairs.first_riser_x + 0.05 and pitch > 0.1:
            rear = -max(pitch - slope + math.radians(self.mount_margin_deg), 0.0)
        else:
            rear = math.radians(self.climb_rear_deg)
        if x_front > stairs.top_edge_x - 0.05:
            front = -(pitch + math.radians(self.crest_deg))
        elif x_front < stairs.first_riser_x - 0.05 and pitch < 0.1:
            front = math.radians(self.approach_deg)
        elif x_rear < stairs.first_riser_x:
            front = slope - pitch
        else:
            front = 0.0
        return _action(front, rear)


REFERENCE_CONTROLLERS = ("scripted", "flat", "paper-posture", "random")


def make_controller(name: str, seed: int | None = None):
    """A reference controller by name (see ``REFERENCE_CONTROLLERS``)."""
    if name == "scripted":
        return ScriptedController()
    if name == "flat":
        return ConstantController(0.0, 0.0)
    if name == "paper-posture":
        return ConstantController(90.0, -90.0)
    if name == "random":
        return RandomController(seed)
    raise ValueError(f"unknown controller {name!r}; allowed: {', '.join(REFERENCE_CONTROLLERS)}")
