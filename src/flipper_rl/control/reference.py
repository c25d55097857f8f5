"""Reference controllers: baselines that bound what a learned policy should do.

A controller is any object with ``reset(seed)`` and ``act(obs, env) -> action``.
``env`` is the unwrapped :class:`FlipperStairsEnv`; only ``scripted`` reads its
ground truth (``env.true_state()``: the pose and the terrain), which no learned policy ever sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flipper_rl.sim.flipper_topology import TOPOLOGIES, FlipperServo
from flipper_rl.sim.robot import FLIPPER_LIMIT_RAD, TRACK_HALF_LENGTH_M

NEXT_LEAD_M = 0.6
"""How far ahead of the front of the tracks the scripted controller starts on the next obstacle: the
flippers reach 0.35 m ahead, and need the rest to reach their angle (57 deg/s at 0.2 m/s)."""


def _servos(env) -> tuple[FlipperServo, ...]:
    """The flipper servos of ``env``'s robot (two pairs where it names no robot)."""
    robot = getattr(env, "robot_description", None)
    return TOPOLOGIES["pairs"] if robot is None else robot.flipper_servos


def _action(front_rad: float, rear_rad: float, servos: tuple[FlipperServo, ...] = TOPOLOGIES["pairs"],
            roll_rad: float = 0.0) -> np.ndarray:
    """The env-scale flipper action: each servo's end's angle, a single flipper's raised by its side's
    sign times ``roll_rad`` (a pair, both sides, is not: its sign is 0, and x + 0.0 is x to the bit)."""
    ends = {"front": front_rad, "rear": rear_rad}
    rad = np.array([ends[s.end] + s.side_sign * roll_rad for s in servos])
    return np.clip(rad / FLIPPER_LIMIT_RAD, -1.0, 1.0).astype(np.float32)


class ConstantController:
    """Holds the front and the rear flippers at fixed angles."""

    def __init__(self, front_deg: float, rear_deg: float):
        self.angles_rad = (math.radians(front_deg), math.radians(rear_deg))

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs, env) -> np.ndarray:
        return _action(*self.angles_rad, _servos(env))


class RandomController:
    """Uniform random flipper targets, seeded."""

    def __init__(self, seed: int | None = None):
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, obs, env) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, size=len(_servos(env))).astype(np.float32)


@dataclass
class ScriptedController:
    """Phase logic on the true pose and the known terrain geometry, obstacle by obstacle.

    The obstacle in charge is the first of the terrain's :class:`~flipper_rl.sim.terrain.base.Feature`
    whose end the rear of the tracks has not passed (past the last one, still the last one), or
    the next one once the front of the tracks is past that end and within ``NEXT_LEAD_M`` of the next.

    Going up (a flight, a curb, a ramp), by where the ends of the tracks are:

    1. approach: front flippers raised (``approach_deg``) to catch the first nosing;
    2. mounting (rear of the tracks still on the floor): front flippers laid along
       the flight's slope; rear flippers pushed down just enough to keep the
       pitch ``mount_margin_deg`` under the slope, which keeps the chassis on
       the nosings instead of propped nose-up on its rear flippers;
    3. climbing: front flat, rear slightly down (``climb_rear_deg``): level
       flippers prop the chassis a few degrees steeper than the flight and it
       slips at low friction; raised ones let it tip over backwards;
    4. top edge: front flippers pointed down ``crest_deg`` below the horizon so the
       chassis tips onto the landing gently (not at the end of a level feature, a side slope's run or a
       rough patch: there is no edge; there the front flippers stay flat).

    Going down (a flight, a curb, a ramp):

    1. approach: flippers level (pointed down on the landing they would prop the nose up);
    2. first edge (front of the tracks within 0.1 m of it): front flippers pointed
       ``edge_front_deg`` below the horizon, so their tips meet the treads below before the
       chassis' centre passes the edge, and it tips forward onto them instead of dropping
       (this halves the swing against flat flippers, which also get down);
    3. on the flight: front flippers laid along it, rear flat: the longest footprint;
    4. foot: front flippers ``bottom_front_deg`` (below the chassis) until the end: they ease
       the nose onto the floor; raised, they let the nose dig in and the chassis pitch-poles.

    Attributes:
        approach_deg: Front flipper angle on the approach.
        slow_zone_m / slow_tilt_deg / slow_action: The speed rule's zone past an edge, its tilt, and the
            speed action it sends there (0: 62.5 % of the belt speed; slower stalls the chair on the
            edge it is tipping over). With the speed action only.
        mount_margin_deg: Pitch margin below the slope kept while mounting.
        climb_rear_deg: Rear flipper angle on the flight.
        crest_deg: Front flipper angle below the horizon at the top edge of an ascent.
        edge_front_deg: Front flipper angle below the horizon at the first edge of a descent.
        bottom_front_deg: Front flipper angle (relative to the chassis) at the foot of a descent.
        roll_press: On a robot with a servo per flipper, while the chassis pitches less than
            ``roll_press_pitch_deg``, each flipper's angle is its end's less this times the chassis roll
            on the high side (pressed down: it lifts that side onto a step under one track) and plus as
            much on the low side (raised, out of the way); at 0 the pairs' rule on both sides. Pairs
            ignore it. On b-free-four, 50 held-out episodes at seed 600000: side steps 0.84 success at 0
            (a one-track step hardly pitches the chassis, so the mount phase stalls), 1.00 at 2 (b-free's
            pairs: 0.94; without the pitch gate 0.96 at 1, 1.00 at 2); angled flights 1.00 at 0 and at 2,
            but 0.32 with 14 flips without the gate (pressing the high side down on a flight rolls it on).
        roll_press_pitch_deg: The pitch below which the roll rule acts (a step, not a flight).
    """

    approach_deg: float = 30.0
    mount_margin_deg: float = 10.0
    climb_rear_deg: float = -10.0
    crest_deg: float = 50.0
    edge_front_deg: float = 65.0
    bottom_front_deg: float = -20.0

    roll_press: float = 2.0
    roll_press_pitch_deg: float = 10.0

    slow_zone_m: float = 0.4
    slow_tilt_deg: float = 20.0
    slow_action: float = 0.0

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs, env) -> np.ndarray:
        """The flipper targets, then the extra levers the env's ``actions`` ask for, as simple rules:
        the seat levelled (its target = the chassis pitch), the belts slowed to their slowest within
        ``slow_zone_m`` of an edge the chassis tips over (a descent's first edge, an ascent's crest)
        or while the chassis tilts more than ``slow_tilt_deg`` and is turning, as real chairs do."""
        flippers = self._flippers(env)
        layout = getattr(env, "layout", None)
        if layout is None or layout.size == len(flippers):
            return flippers
        state = env.true_state()
        out = np.zeros(layout.size, dtype=np.float32)
        out[:len(flippers)] = flippers
        if layout.seat_index is not None:
            limit = math.radians(env.robot_description.seat.pitch_limit_deg)
            out[layout.seat_index] = float(np.clip(state["pitch_rad"] / limit, -1.0, 1.0))
        if layout.speed_index is not None:
            out[layout.speed_index] = self.slow_action if self._slow(state, env) else 1.0
        return out

    def _slow(self, state, env) -> bool:
        x = float(state["position_m"][0])
        edges = [f.x_start if not f.up else f.x_end for f in state["terrain"].features()
                 if not f.up or f.slope_rad > 0.0]  # a level feature's end is no edge to tip over
        near = any(0.0 < x - e < self.slow_zone_m for e in edges)  # tipping over it, not before: slow there stalls
        turning = abs(float(env.robot.gyro[1])) > 0.1
        return near or (abs(state["pitch_rad"]) > math.radians(self.slow_tilt_deg) and turning)

    def _flippers(self, env) -> np.ndarray:
        state = env.true_state()
        pitch = state["pitch_rad"]
        x = state["position_m"][0]
        # The robot's own track length (its description), not the default robot's.
        half = getattr(getattr(env, "robot_description", None), "track_half_length_m", TRACK_HALF_LENGTH_M)
        reach = half * math.cos(pitch)
        x_front, x_rear = x + reach, x - reach
        features = state["terrain"].features()
        i = next((i for i, f in enumerate(features) if x_rear < f.x_end + 0.05), len(features) - 1)
        done_with_it = x_front > features[i].x_end + 0.05
        if done_with_it and i + 1 < len(features) and x_front > features[i + 1].x_start - NEXT_LEAD_M:
            i += 1  # the front is done with this obstacle and close to the next one: prepare for it
        feature = features[i]
        front, rear = (self._up if feature.up else self._down)(feature, pitch, x_front, x_rear)
        # single flippers (a four-flipper robot) also act on roll: the high side's pressed down, the low
        # side's raised (positive roll = left side up), which lifts the side on a one-track step onto it;
        # pairs cannot, and do not
        press = self.roll_press if abs(pitch) < math.radians(self.roll_press_pitch_deg) else 0.0
        return _action(front, rear, _servos(env), -press * self._roll(env))

    @staticmethod
    def _roll(env) -> float:
        robot = getattr(env, "robot", None)
        if robot is None:
            return 0.0
        rot = robot.rotation
        return float(np.arctan2(rot[2, 1], rot[2, 2]))

    def _up(self, f, pitch: float, x_front: float, x_rear: float) -> tuple[float, float]:
        slope = f.slope_rad
        if x_rear < f.x_start + 0.05 and pitch > 0.1:
            rear = -max(pitch - slope + math.radians(self.mount_margin_deg), 0.0)
        else:
            rear = math.radians(self.climb_rear_deg)
        # a level feature (a side slope's run, a rough patch) ends on level ground: no top edge to tip over
        if x_front > f.x_end - 0.05 and slope > 0.0:
            front = -(pitch + math.radians(self.crest_deg))
        elif x_front < f.x_start - 0.05 and pitch < 0.1:
            front = math.radians(self.approach_deg)
        elif x_rear < f.x_start:
            front = slope - pitch
        else:
            front = 0.0
        return front, rear

    def _down(self, f, pitch: float, x_front: float, x_rear: float) -> tuple[float, float]:
        if x_front < f.x_start - 0.1:
            front = 0.0  # pointed down on the landing, the flippers would prop the nose up
        elif x_front < f.x_end + 0.05:
            if pitch > 0.05 - f.slope_rad:  # still tipping over the first edge
                front = max(-math.radians(self.edge_front_deg) - pitch, -FLIPPER_LIMIT_RAD)
            else:
                front = -f.slope_rad - pitch
        else:
            front = math.radians(self.bottom_front_deg)
        return front, 0.0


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
