"""The sensor side of an episode's domain randomisation: noisy, holed and dropped depth frames, a
biased and noisier IMU (the physical side is :mod:`flipper_rl.envs.dynamics`).

Without randomisation nothing here draws a random number, so that an env without it gives exactly
the episodes it gave before randomisation existed.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from flipper_rl.sim.randomization import (
    NOMINAL,
    RANDOMIZATIONS,
    DomainRandomization,
    Perturbation,
    imu_offsets,
    randomization,
)
from flipper_rl.sim.sensor_noise import FrameDropper, kinect_depth_noise
from flipper_rl.sim.sensors import DepthCameraSpec
from flipper_rl.sim.terrain.base import SPLITS
from flipper_rl.validation import show


def check_randomization(value: Any, control_dt_s: float) -> DomainRandomization | None:
    """The env's ``randomization``: None, a :class:`DomainRandomization`, or a preset name with an
    optional split after a colon (``"full"``, ``"full:train"``, ``"sensors:heldout"``), whose longest
    action delay is below the env's ``control_dt_s``.

    Raises:
        ValueError: Anything else, naming the value and the allowed names and splits.
    """
    if value is None:
        return None
    rand = value if isinstance(value, DomainRandomization) else None
    if isinstance(value, str):
        name, colon, split = value.partition(":")
        if name in RANDOMIZATIONS and (split in SPLITS or not colon):
            rand = randomization(name, split or "all")
    if rand is not None:
        if rand.action_delay_s[1] >= control_dt_s:
            raise ValueError(f"randomization={show(value)} delays actions by up to {rand.action_delay_s[1]} s; "
                             f"allowed: delays below the control step (control_dt_s={control_dt_s})")
        return rand
    raise ValueError(f"randomization={show(value)}; allowed: None, a DomainRandomization, or one of "
                     f"{', '.join(RANDOMIZATIONS)} optionally followed by ':' and a split ({', '.join(SPLITS)})")


def _constant(rand: DomainRandomization) -> bool:
    """Whether every range of ``rand`` holds one value (or none): its draws never vary."""
    for f in dataclasses.fields(rand):
        value = getattr(rand, f.name)
        if isinstance(value, tuple) and len(value) == 2 and value[0] != value[1]:
            return False
    return True


class EpisodeSensors:
    """Per-episode sensor corruption: draws the episode's perturbation and applies its sensor part."""

    def __init__(self, camera: DepthCameraSpec):
        self.camera = camera
        self.p: Perturbation = NOMINAL
        self._drop = {True: FrameDropper(), False: FrameDropper()}
        self._bias = np.zeros(6)
        self._std = np.zeros(6)
        self._imu_exact = True  # no bias and no extra noise: the IMU passes through (decided once an episode)

    def start(self, rand: DomainRandomization | None, rng: np.random.Generator) -> Perturbation:
        """Draw the episode's perturbation from ``rand`` (NOMINAL without one, drawing nothing; a
        randomisation whose every range is one value gives that value, drawing nothing either)."""
        if rand is None:
            self.p = NOMINAL
        elif _constant(rand):
            self.p = rand.draw(np.random.default_rng(0))  # any generator gives the same: nothing varies
        else:
            self.p = rand.draw(rng)
        for dropper in self._drop.values():
            dropper.reset()
        self._bias, self._std = imu_offsets(self.p)
        self._imu_exact = not (self._bias.any() or self._std.any())
        return self.p

    def depth(self, frame: np.ndarray, front: bool, rng: np.random.Generator) -> np.ndarray:
        """A captured depth frame as the episode's camera delivers it."""
        p = self.p
        if p.depth_noise or p.depth_hole_fraction > 0:
            frame = kinect_depth_noise(frame, rng, p.depth_hole_fraction, self.camera.min_range_m,
                                       self.camera.max_range_m, axial=p.depth_noise)
        if p.depth_drop_prob > 0:
            frame = self._drop[front](frame, rng, p.depth_drop_prob)
        return frame

    def imu(self, gyro: np.ndarray, accel: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """True gyro and accelerometer values with the episode's bias and extra noise."""
        if self._imu_exact:
            return gyro, accel
        raw = np.concatenate([gyro, accel]) + self._bias + self._std * rng.standard_normal(6)
        return raw[:3], raw[3:]
