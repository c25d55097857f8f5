"""What the runtime accepts of a sensor's messages: stamps, values and staleness (docs/deploy.md, clauses F1-F9).

A :class:`Channel` holds one sensor's inputs (a depth camera's frames, the flipper encoders) between two
control steps and the newest *valid* one: a stamp that is not finite is rejected on arrival; at the step
that takes them, an input stamped more than the tolerance after that step's time (from the future) or
before the sensor's newest valid input (out of order) is rejected; of the rest the newest becomes the
valid input. Every rejection is counted and makes the next step a fault for that sensor. Staleness is
measured from the valid input only, so no rejected message can keep a sensor looking fresh.
"""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np

from flipper_rl.deploy.contract_fields import flipper_count

MAX_PENDING = 64
"""Inputs kept between two steps; beyond this the oldest-stamped are dropped (they could only lose to
the newer ones), so a caller that stops stepping cannot grow the runtime's memory."""


def flipper_limits(contract) -> tuple[np.ndarray, np.ndarray]:
    """The lowest and highest command (rad) of each flipper servo of an exported model's contract.

    A continuous policy's command is ``action * scale + offset`` with the action within its bounds; a
    discrete policy's targets are clipped to ``+-limit_rad``.
    """
    raw = contract.raw
    n = flipper_count(contract.command_names)
    if contract.kind == "q":
        limit = float(raw["discrete"]["limit_rad"])
        return np.full(n, -limit), np.full(n, limit)
    action, command = raw["outputs"][0], raw["outputs"][1]["components"][:n]
    low, high = np.asarray(action["low"][:n], float), np.asarray(action["high"][:n], float)
    scale, offset = np.array([c["scale"] for c in command], float), np.array([c["offset"] for c in command], float)
    ends = np.stack([low * scale + offset, high * scale + offset])
    return ends.min(axis=0), ends.max(axis=0)


def check_within_limits(name: str, flippers, limits: tuple[np.ndarray, np.ndarray]) -> None:
    """Refuse flipper angles (one per servo) outside ``limits`` (clause F9); None passes.

    Raises:
        ValueError: One line naming the field, the value and the allowed range, or the wrong count.
    """
    if flippers is not None and len(flippers) != len(limits[0]):
        raise ValueError(f"{name}={tuple(flippers)!r} has {len(flippers)} angles; allowed: {len(limits[0])}, one per "
                         "flipper servo of the model")
    for i, v in enumerate(flippers or ()):
        if not limits[0][i] <= v <= limits[1][i]:
            raise ValueError(f"{name}[{i}]={v!r} is outside the model's flipper limits; "
                             f"allowed: {limits[0][i]:.4g} to {limits[1][i]:.4g} rad")


def sighted(frame: np.ndarray, blind_fraction: float) -> bool:
    """Whether a policy-grid frame is not blind (clause F5): at least one pixel, and at least
    ``blind_fraction`` of them, hold a reading (the resampler makes NaN, inf, zero and out-of-range pixels
    0, the no-reading value of training)."""
    valid = int(np.count_nonzero(frame > 0))
    return valid > 0 and valid >= blind_fraction * frame.size


def encoder_problem(angles: np.ndarray, limits: tuple[np.ndarray, np.ndarray], margin_rad: float) -> str | None:
    """Why an encoder reading is rejected (clause F4): an angle not finite or outside the flipper limits by
    more than ``margin_rad``, or not one angle per flipper servo; None if taken."""
    if angles.shape != limits[0].shape:
        return f"{angles.size} flipper angles; allowed: {limits[0].size}, one per flipper servo of the model"
    if np.all(np.isfinite(angles)) and np.all(angles >= limits[0] - margin_rad) and np.all(
            angles <= limits[1] + margin_rad):
        return None
    return (f"reading {angles.tolist()} rad is not finite or outside the flipper limits {limits[0].tolist()} "
            f"to {limits[1].tolist()} (+- {margin_rad})")


def step_time_problem(t: float, last_s: float | None) -> str | None:
    """Why ``step(t)`` must be refused (clause F7), or None: a time that is not finite, or not after the
    last accepted step's."""
    if not math.isfinite(t):
        return f"step time {t!r} is not finite"
    if last_s is not None and t <= last_s:
        return f"step time {t!r} s is not after the last step's {last_s!r} s"
    return None


class Channel:
    """One sensor's inputs between control steps and its newest valid input.

    Args:
        name: The sensor, for the fault reasons (``"front depth"``, ``"flipper encoders"``).

    Attributes:
        rejected: Inputs rejected since the runtime was made (``reset`` keeps the count).
        valid: ``(stamp_s, value)`` of the newest valid input, or None since ``reset``.
        sighted_s: A camera's: the stamp of the newest valid input that was not blind, or None.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.rejected = 0
        self.reset()

    def reset(self) -> None:
        """Forget every input (a new episode); the rejection count stays."""
        self.pending: list[tuple[float, Any, bool]] = []
        self.valid: tuple[float, Any] | None = None
        self.sighted_s: float | None = None
        self.blind = False  # whether the valid input is a blind frame
        self._problem: str | None = None

    def reject(self, why: str) -> bool:
        """Count a rejected input; its reason makes the next step a fault. Returns False."""
        self.rejected += 1
        self._problem = self._problem or f"{self.name}: {why}"
        return False

    def offer(self, stamp_s: float, value: Any, sighted: bool = True) -> bool:
        """An arriving input; False (counted) if its stamp is not finite. ``sighted``: a camera frame that
        is not blind."""
        if not math.isfinite(stamp_s):
            return self.reject(f"stamp {stamp_s!r} is not finite")
        self.pending.append((stamp_s, value, sighted))
        if len(self.pending) > MAX_PENDING:
            self.pending.remove(min(self.pending, key=lambda p: p[0]))
        return True

    def take(self, t: float, tolerance_s: float, timeout_s: float) -> str | None:
        """Take the inputs that arrived before the step at ``t`` and say why the sensor is a fault, or None.

        Args:
            t: The step's time (s). tolerance_s: How far after ``t`` a stamp may lie. timeout_s: The
                oldest a valid input may be.
        """
        newest = self.valid[0] if self.valid is not None else -math.inf
        best = None
        for stamp, value, sighted in self.pending:
            if stamp > t + tolerance_s:
                self.reject(f"stamp {stamp!r} s is more than {tolerance_s} s after the step's {t!r} s")
            elif stamp < newest:
                self.reject(f"stamp {stamp!r} s is before its newest valid input's {newest!r} s")
            elif best is None or stamp >= best[0]:
                best = (stamp, value, sighted)
        self.pending = []
        if best is not None:
            self.valid, self.blind = best[:2], not best[2]
            if best[2]:
                self.sighted_s = best[0]
        problem, self._problem = self._problem, None
        if problem is not None:
            return problem
        if self.valid is None:
            return f"{self.name}: no valid input yet"
        if t - self.valid[0] > timeout_s:
            return f"{self.name}: newest valid input {t - self.valid[0]:.3g} s old, more than {timeout_s} s"
        return None

    def blind_problem(self, t: float, blind_timeout_s: float) -> str | None:
        """A camera's: why its frames count as blind at ``t`` (clause F5), or None."""
        if self.sighted_s is None:
            return f"{self.name}: no frame with enough valid pixels since reset()"
        if self.blind and t - self.sighted_s > blind_timeout_s:
            return f"{self.name}: blind for {t - self.sighted_s:.3g} s, more than {blind_timeout_s} s"
        return None


class ImuGate:
    """The IMU's stamps before :class:`~flipper_rl.deploy.imu.ImuAverager` (clauses F2, F3, F6): a sample
    stamped after the step's time by more than the tolerance, or any rejected sample, is a fault; the
    newest sample taken must be younger than the timeout.

    Args:
        averager: The averager the samples go to (it rejects non-finite and out-of-order samples).
    """

    def __init__(self, averager) -> None:
        self.averager = averager
        self.future = 0
        self.reset()

    @property
    def rejected(self) -> int:
        """Samples rejected since the gate was made."""
        return self.averager.rejected + self.future

    def reset(self) -> None:
        """Forget every sample (a new episode); the counts stay."""
        self.averager.reset()
        self._stamps: list[float] = []  # accepted stamps not yet taken by a step, ascending
        self._valid_s: float | None = None
        self._seen = self.rejected

    def add(self, stamp_s: float, gyro_rad_s, accel_mps2) -> bool:
        """One sample; False if the averager rejects it."""
        if not self.averager.add(stamp_s, gyro_rad_s, accel_mps2):
            return False
        self._stamps.append(stamp_s)
        return True

    def take(self, t_prev_s: float | None, t: float, tolerance_s: float,
             timeout_s: float) -> tuple[np.ndarray | None, str | None]:
        """The reading of the period ``(t_prev_s, t]`` and why the IMU is a fault at ``t`` (or None)."""
        rejected, self._seen = self.rejected - self._seen, self.rejected
        if self._stamps and self._stamps[-1] > t + tolerance_s:
            # a sample from the future would hold every later one back as out of order: drop them all
            stamp = self._stamps[-1]
            self.future += 1
            self.averager.reset()
            self._stamps, self._seen = [], self.rejected
            return None, f"IMU: sample stamped {stamp!r} s, more than {tolerance_s} s after the step's {t!r} s"
        n = bisect.bisect_right(self._stamps, t)
        if n:
            self._valid_s = self._stamps[n - 1]
            del self._stamps[:n]
        reading = self.averager.reading(t_prev_s, t)
        if rejected:
            return reading, f"IMU: {rejected} sample(s) rejected (not finite or out of order)"
        if reading is None:
            return None, f"no IMU sample since {t_prev_s}"
        if t - self._valid_s > timeout_s:
            return reading, f"IMU: newest sample {t - self._valid_s:.3g} s old, more than {timeout_s} s"
        return reading, None
