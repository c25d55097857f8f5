"""The chair side of the env: which robot, which passenger, which levers, which perturbation.

:class:`Chair` takes the env's chair part (robot and passenger), its levers and its randomisation
(:mod:`flipper_rl.envs.parts`, where each keyword is described and checked) and does what they mean to
an episode: it draws and applies the episode's perturbation (:mod:`flipper_rl.envs.dynamics`,
:mod:`flipper_rl.envs.perturbed`), sends actions to the servos, the belts and the seat
(:mod:`flipper_rl.envs.actions`), levels the seat and measures the tip-over margin
(:mod:`flipper_rl.sim.stability`). The env (:mod:`flipper_rl.envs.flipper`) keeps the episode.

Info entries it adds to every step: ``stability_margin_deg`` (force-angle tip-over margin, None
without ground contact), ``static_margin_deg`` (gravity alone), ``min_stability_margin_deg`` (the
episode's running minimum), ``min_sustained_margin_deg`` (the running minimum of the margin held for
``SUSTAIN_STEPS`` steps; None before that many), ``max_tilt_deg`` (the episode's largest chassis tilt
from upright: stairs tilt a chair by at most 39 deg, :mod:`flipper_rl.sim.costs`), ``seat_pitch_rad``,
``belt_speed_mps``, ``perturbation`` and ``robot``;
and the step's safety costs, ``cost`` and ``cost_<term>`` (:mod:`flipper_rl.sim.costs`).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import Any

import mujoco
import numpy as np

from flipper_rl.envs.actions import ActionLayout
from flipper_rl.envs.dynamics import ModelParameters, delay_substeps, split_chunks
from flipper_rl.envs.parts import ActionsPart, ChairPart
from flipper_rl.envs.perturbed import EpisodeSensors
from flipper_rl.envs.steering import centre_line_turn
from flipper_rl.sim.costs import SafetyCosts
from flipper_rl.sim.randomization import NOMINAL, DomainRandomization, Perturbation
from flipper_rl.sim.robot import RobotHandles
from flipper_rl.sim.scalar import clip
from flipper_rl.sim.sensors import DepthCameraSpec
from flipper_rl.sim.stability import StabilityMeter

SUSTAIN_STEPS = 4
"""Control steps (1 s at the default 0.25 s) a margin must last to count in ``min_sustained_margin_deg``:
the flips measured on the 120 kg cells took about 1 s from a positive margin to going over."""


def _deg(angle_rad: float) -> float | None:
    """Degrees, None where there is no value (no ground contact: airborne; no step measured yet).

    ``math`` on the plain float: the same product as ``np.degrees`` (x * (180 / pi)) without a ufunc call.
    """
    return math.degrees(angle_rad) if math.isfinite(angle_rad) else None


class Chair:
    """The env's chair part, its levers and its randomisation, and what they do in an episode.

    Args:
        part: The robot and its passenger.
        actions: The levers (the seat loop runs when the seat is not one of them).
        layout: Where each action component lives (:attr:`~flipper_rl.envs.spec.FlipperEnvSpec.layout`).
        randomization: The episode draws' ranges, or None.
        camera: The depth cameras' intrinsics (for the per-episode depth noise and drops).
    """

    def __init__(self, part: ChairPart, actions: ActionsPart, layout: ActionLayout,
                 randomization: DomainRandomization | None, camera: DepthCameraSpec):
        self.description = part.description
        self.passenger_kg = part.passenger_kg
        self.passenger_com_dz_m = part.passenger_com_dz_m
        self.layout = layout
        self.seat_levelling = actions.seat_levelling
        self._steered = actions.steering == "centre-line"
        self.randomization = randomization
        self.sensors = EpisodeSensors(camera)
        self.flipper_limit_rad = float(np.radians(self.description.servos.limit_deg))
        self.seat_limit_rad = float(np.radians(self.description.seat.pitch_limit_deg))
        self.perturbation: Perturbation = NOMINAL
        self.safety = SafetyCosts()
        self._params: ModelParameters | None = None

    # --- per model and per episode -----------------------------------------------------------
    def load(self, model: mujoco.MjModel, robot: RobotHandles, fresh: bool) -> None:
        """A model was compiled (``fresh``) or reused; ``robot`` are its new handles."""
        if fresh or self._params is None:
            self.stability = StabilityMeter(model)
            self._params = ModelParameters(model, robot)
        self.robot = robot
        # The chair's own seat loop runs on a pitching seat unless the agent sets the seat.
        self._seat_auto = (robot.seat_actuator is not None and self.layout.seat_index is None
                           and self.seat_levelling)

    @property
    def belt_nominal(self) -> np.ndarray | None:
        """The compiled model's belt surfacevel (None before the first model)."""
        return None if self._params is None else self._params.belt_nominal

    def start(self, data: mujoco.MjData, rng: np.random.Generator, chunks: list[int], physics_dt_s: float,
              n_substeps: int, belt_speed_mps: float) -> Perturbation:
        """Draw the episode's perturbation and apply it to the model (before the robot is placed:
        mj_setConst leaves the data at the model's reference pose)."""
        self.perturbation = self.sensors.start(self.randomization, rng)
        if self.passenger_kg is not None and self.perturbation.passenger_kg is not None:
            # The env's passenger (a matrix cell's) is the one on the seat; the draw still happened, so the
            # rest of the episode's random stream is what it was.
            self.perturbation = dataclasses.replace(self.perturbation, passenger_kg=self.passenger_kg)
        self._params.apply(data, self.perturbation, self.passenger_kg, self.passenger_com_dz_m)
        self.pieces = split_chunks(chunks, delay_substeps(self.perturbation.action_delay_s, physics_dt_s,
                                                          n_substeps))
        self.belt_mps = belt_speed_mps * self.perturbation.belt_speed_scale
        self._min_margin_rad = self._min_sustained_rad = np.inf
        self._max_tilt_rad = 0.0
        self._recent: deque[float] = deque(maxlen=SUSTAIN_STEPS)
        return self.perturbation

    # --- acting --------------------------------------------------------------------------------
    def apply(self, act: np.ndarray) -> None:
        """Send an action to the servos (and the belts and the seat, when the layout has them)."""
        self.robot.set_flipper_targets(act[:self.layout.n_flippers] * self.flipper_limit_rad)
        if self.layout.seat_index is not None:
            self.robot.set_seat_target(float(act[self.layout.seat_index]) * self.seat_limit_rad)
        if self.layout.speed_index is not None:
            self.robot.set_belt_speed(self.belt_mps * self.layout.speed_fraction(act))

    def steer(self) -> None:
        """The driver's turn on the belts' commanded speed, where a driver steers (:mod:`flipper_rl.envs.steering`)."""
        if self._steered:
            rot, robot = self.robot.rotation, self.robot
            turn = centre_line_turn(float(robot.position[1]), math.atan2(rot[1, 0], rot[0, 0]))
            robot.set_belt_speed(robot.belt_speed_mps, turn)

    def level_seat(self) -> None:
        """The chair's own seat loop: hold the seat at the chassis pitch, within the seat's limit."""
        if self._seat_auto:
            lim = self.seat_limit_rad
            self.robot.set_seat_target(float(clip(self.robot.pitch_rad, -lim, lim)))

    # --- reporting -----------------------------------------------------------------------------
    def info(self, data: mujoco.MjData, tilt_rad: float | None = None) -> dict[str, Any]:
        """The chair's entries of a step's info: tip-over margins (this step's and the episode's
        running minimum), seat pitch, belt speed, the perturbation and the robot's name; ``tilt_rad`` is
        the chassis' tilt the env already read of this state (None: read it)."""
        reading = self.stability.measure(data)
        if math.isfinite(reading.dynamic_rad):
            self._min_margin_rad = min(self._min_margin_rad, reading.dynamic_rad)
        # The margin held for SUSTAIN_STEPS steps: the best of the last few, once there are that many
        # (the instantaneous one dips below 0 at every pivot over a nosing and every drop onto the tracks).
        self._recent.append(reading.dynamic_rad if math.isfinite(reading.dynamic_rad) else -math.inf)
        if len(self._recent) == SUSTAIN_STEPS:
            self._min_sustained_rad = min(self._min_sustained_rad, max(self._recent))
        self._max_tilt_rad = max(self._max_tilt_rad, self.robot.tilt_rad if tilt_rad is None else tilt_rad)
        return dict(stability_margin_deg=_deg(reading.dynamic_rad), static_margin_deg=_deg(reading.static_rad),
                    max_tilt_deg=math.degrees(self._max_tilt_rad),
                    min_stability_margin_deg=_deg(self._min_margin_rad),
                    min_sustained_margin_deg=_deg(self._min_sustained_rad), seat_pitch_rad=self.robot.seat_pitch_rad,
                    belt_speed_mps=self.robot.belt_speed_mps, perturbation=self.perturbation,
                    robot=self.description.name)

    def costs(self, flipped: bool, tilt_rad: float) -> dict[str, float]:
        """The step's safety costs (:mod:`flipper_rl.sim.costs`) as ``cost_<term>`` and their sum ``cost``, for the
        chassis' ``tilt_rad`` the env measured."""
        # the seat's pitch from level: the chassis' pitch less the seat's own (positive = front down)
        terms = self.safety.terms(flipped, tilt_rad, self.robot.pitch_rad - self.robot.seat_pitch_rad)
        return {"cost": float(sum(terms.values())), **{f"cost_{k}": v for k, v in terms.items()}}
