"""The passenger's ride by ISO 2631-1 (whole-body vibration): weighted accelerations at the seat.

From the seat's acceleration sampled at the physics rate (400 Hz; ``seat_accel`` in the robot's MJCF,
a site at the passenger's seat surface, in the seat's frame: x forward, y left, z up):

- the frequency weightings of ISO 2631-1:1997 Annex A, built from the standard's analog transfer
  functions (band limiting, acceleration-velocity transition, upward step) and discretised with
  ``scipy.signal`` (bilinear transform, second-order sections): Wk for the vertical axis, Wd for the
  horizontal ones;
- per axis the weighted RMS ``a_w`` (m/s^2), the vibration dose value VDV = (int a_w^4 dt)^(1/4)
  (m/s^1.75), the maximum transient vibration value MTVV (the largest running RMS over 1 s) and the
  crest factor (peak over RMS; above 9 the standard asks for VDV beside the RMS);
- the point vibration total value ``a_v = sqrt(sum (k a_w)^2)`` with the comfort multiplying factors
  k = 1 on all three axes at the seat surface (clause 8.2) and its comfort band (clause C.2.3);
- the peak jerk of the vertical acceleration (low-passed at 20 Hz before differencing), the seat's peak
  pitch from level and peak pitch rate.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from scipy import signal

WEIGHTINGS = {
    # f1, f2 band limits; f3, f4, Q4 acceleration-velocity transition; f5, Q5, f6, Q6 upward step (Hz)
    "Wk": dict(f1=0.4, f2=100.0, f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91),
    "Wd": dict(f1=0.4, f2=100.0, f3=2.0, f4=2.0, q4=0.63, f5=None, q5=None, f6=None, q6=None),
}
"""ISO 2631-1:1997 Table A.2 parameters of the weightings used at a seat."""
AXIS_WEIGHTING = ("Wd", "Wd", "Wk")
"""Weighting of the seat's x (fore-aft), y (lateral) and z (vertical) axes."""
COMFORT_FACTORS = (1.0, 1.0, 1.0)
"""Multiplying factors k of the seat surface's x, y, z for comfort (ISO 2631-1 clause 8.2.2)."""
BANDS = ((0.315, "not uncomfortable"), (0.63, "a little uncomfortable"), (1.0, "fairly uncomfortable"),
         (1.6, "uncomfortable"), (2.5, "very uncomfortable"), (np.inf, "extremely uncomfortable"))
"""ISO 2631-1 Annex C.2.3 comfort reactions by a_v (m/s^2): each band's upper edge (the standard's bands
overlap; each value here is given the band whose lower edge it passed last)."""
MTVV_WINDOW_S = 1.0
JERK_CUTOFF_HZ = 20.0
MIN_FS_HZ = 250.0
"""Lowest sampling rate the figures accept: the weightings reach 100 Hz, 2.5 samples a cycle there."""
CONVERGED_PHYSICS_DT_S = 0.00125
"""The longest physics step at which the seat's figures are converged: at the env's default 2.5 ms the
seat's a_v is about twice what it converges to; at 1.25 ms it is within about 10 % of 0.625 ms
(``benchmarks/comfort_convergence.py``, docs/comfort.md)."""


def analog_weighting(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (``scipy.signal`` polynomial form in s) of a weighting's analog transfer
    function H(s) = Hh Hl Ht Hs (ISO 2631-1 A.2)."""
    p = WEIGHTINGS[name]
    w = {k: 2 * np.pi * v for k, v in p.items() if k.startswith("f") and v is not None}
    q1 = 1 / np.sqrt(2)
    num, den = np.array([1.0, 0.0, 0.0]), np.array([1.0, w["f1"] / q1, w["f1"] ** 2])  # high-pass Hh
    num = np.polymul(num, [w["f2"] ** 2])
    den = np.polymul(den, [1.0, w["f2"] / q1, w["f2"] ** 2])  # low-pass Hl
    # transition Ht = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)
    num = np.polymul(num, [1 / w["f3"], 1.0])
    den = np.polymul(den, [1 / w["f4"] ** 2, 1 / (p["q4"] * w["f4"]), 1.0])
    if p["f5"] is not None:  # upward step Hs = (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2): 1 above f6
        num = np.polymul(num, [1.0, w["f5"] / p["q5"], w["f5"] ** 2])
        den = np.polymul(den, [1.0, w["f6"] / p["q6"], w["f6"] ** 2])
    return num, den


def analog_gain(name: str, freq_hz: np.ndarray) -> np.ndarray:
    """|H(j 2 pi f)| of a weighting: the weighting factors the standard tabulates."""
    num, den = analog_weighting(name)
    _, h = signal.freqs(num, den, worN=2 * np.pi * np.asarray(freq_hz, float))
    return np.abs(h)


@lru_cache(maxsize=8)
def digital_weighting(name: str, fs_hz: float) -> np.ndarray:
    """The weighting as second-order sections at the sampling rate ``fs_hz`` (bilinear transform)."""
    num, den = analog_weighting(name)
    z, p, k = signal.tf2zpk(num, den)
    return signal.zpk2sos(*signal.bilinear_zpk(z, p, k, fs_hz))


def weighted(accel: np.ndarray, name: str, fs_hz: float) -> np.ndarray:
    """One axis' acceleration (m/s^2) through a weighting."""
    return signal.sosfilt(digital_weighting(name, float(fs_hz)), np.asarray(accel, float))


def band(av_mps2: float) -> str:
    """The comfort reaction of ISO 2631-1 Annex C for a point vibration total value."""
    return next(label for edge, label in BANDS if av_mps2 < edge)


@dataclass(frozen=True)
class ComfortReport:
    """An episode's ride at the seat (units in the names; per-axis tuples are x, y, z)."""

    weighted_rms_mps2: tuple[float, float, float]
    vdv_mps175: tuple[float, float, float]
    mtvv_mps2: tuple[float, float, float]
    crest_factor: tuple[float, float, float]
    av_mps2: float
    band: str
    peak_jerk_mps3: float
    peak_seat_pitch_deg: float
    peak_seat_pitch_rate_deg_s: float
    duration_s: float

    def to_dict(self) -> dict:
        return asdict(self)


def check_rate(fs_hz: float) -> None:
    """Refuse a sampling rate below :data:`MIN_FS_HZ` (or not a number), naming it."""
    if not fs_hz >= MIN_FS_HZ:
        raise ValueError(f"fs_hz={fs_hz!r}: at least {MIN_FS_HZ:g} Hz is needed (the weightings reach 100 Hz)")


def comfort_report(accel_mps2: np.ndarray, fs_hz: float, seat_pitch_rad: np.ndarray | None = None,
                   seat_pitch_rate_rad_s: np.ndarray | None = None) -> ComfortReport:
    """The ISO 2631-1 figures of one episode.

    Args:
        accel_mps2: Seat acceleration (n, 3), x/y/z of the seat frame, sampled at ``fs_hz``. Gravity may be
            included (an accelerometer's specific force): the weightings' 0.4 Hz high-pass removes it.
        fs_hz: Sampling rate (at least 250 Hz: the weightings reach 100 Hz).
        seat_pitch_rad: The seat's pitch from level per sample (optional).
        seat_pitch_rate_rad_s: Its rate per sample (optional).

    Raises:
        ValueError: Fewer than 2 samples, another shape, a rate below 250 Hz or non-finite samples.
    """
    a = np.asarray(accel_mps2, float)
    if a.ndim != 2 or a.shape[1] != 3 or len(a) < 2:
        raise ValueError(f"accel_mps2 of shape {a.shape}: (n >= 2, 3) samples are needed")
    if not np.all(np.isfinite(a)):
        raise ValueError("accel_mps2 holds NaN or infinite samples")
    check_rate(fs_hz)
    # remove the first sample's value (gravity, a steady offset) so the filters start at rest
    aw = np.stack([weighted(a[:, i] - a[0, i], AXIS_WEIGHTING[i], fs_hz) for i in range(3)], axis=1)
    dt = 1.0 / fs_hz
    rms = np.sqrt(np.mean(aw**2, axis=0))
    vdv = (np.sum(aw**4, axis=0) * dt) ** 0.25
    win = max(1, int(round(MTVV_WINDOW_S * fs_hz)))
    kernel = np.ones(win) / win
    running = np.sqrt(np.stack([np.convolve(aw[:, i] ** 2, kernel, mode="valid" if len(aw) >= win else "full")
                                for i in range(3)], axis=1))
    mtvv = running.max(axis=0)
    crest = np.where(rms > 0, np.abs(aw).max(axis=0) / np.where(rms > 0, rms, 1.0), 0.0)
    av = float(np.sqrt(np.sum((np.asarray(COMFORT_FACTORS) * rms) ** 2)))
    sos = signal.butter(2, JERK_CUTOFF_HZ, fs=fs_hz, output="sos")
    jerk = np.diff(signal.sosfilt(sos, a[:, 2] - a[0, 2])) * fs_hz
    pitch = 0.0 if seat_pitch_rad is None else float(np.degrees(np.max(np.abs(seat_pitch_rad))))
    rate = 0.0 if seat_pitch_rate_rad_s is None else float(np.degrees(np.max(np.abs(seat_pitch_rate_rad_s))))
    return ComfortReport(tuple(map(float, rms)), tuple(map(float, vdv)), tuple(map(float, mtvv)),
                         tuple(map(float, crest)), av, band(av), float(np.abs(jerk).max(initial=0.0)), pitch, rate,
                         len(a) * dt)


class StreamingComfort:
    """The weightings and the jerk filter run step by step (their states carried across calls): what the
    ``"comfort"`` reward needs each control step. The first sample is taken as the steady state (gravity,
    a resting seat), as :func:`comfort_report` subtracts it.

    Args:
        fs_hz: Sampling rate (at least 250 Hz).
    """

    def __init__(self, fs_hz: float) -> None:
        check_rate(fs_hz)
        self.fs_hz = float(fs_hz)
        self._sos = [digital_weighting(AXIS_WEIGHTING[i], self.fs_hz) for i in range(3)]
        self._jerk_sos = signal.butter(2, JERK_CUTOFF_HZ, fs=self.fs_hz, output="sos")
        self._zi: list | None = None

    def push(self, accel_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted acceleration (n, 3) and vertical jerk (n,) of the next ``accel_mps2`` samples (n, 3)."""
        a = np.asarray(accel_mps2, float)
        if self._zi is None:
            self._x0 = a[0].copy()
            self._zi = [np.zeros((s.shape[0], 2)) for s in self._sos] + [np.zeros((self._jerk_sos.shape[0], 2))]
            self._last = 0.0
        a = a - self._x0
        aw = np.empty_like(a)
        for i in range(3):
            aw[:, i], self._zi[i] = signal.sosfilt(self._sos[i], a[:, i], zi=self._zi[i])
        smooth, self._zi[3] = signal.sosfilt(self._jerk_sos, a[:, 2], zi=self._zi[3])
        jerk = np.diff(np.concatenate([[self._last], smooth])) * self.fs_hz
        self._last = float(smooth[-1])
        return aw, jerk
