"""The depth cameras' corruptions that domain randomisation parameterises: Kinect noise, holes, dropped frames.

Depth noise follows the Kinect axial model of Nguyen, Izadi and Lovell (2012), "Modeling Kinect sensor
noise for improved 3D reconstruction and tracking": sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 m. The
ranges these are drawn from, per episode: :mod:`flipper_rl.sim.randomization`.
"""

from __future__ import annotations

import numpy as np

from flipper_rl.validation import check_instance, check_number


def kinect_axial_sigma_m(depth_m: np.ndarray | float) -> np.ndarray | float:
    """Std of the Kinect's axial noise at z-depth ``depth_m`` (m), Nguyen, Izadi and Lovell 2012."""
    return 0.0012 + 0.0019 * (np.asarray(depth_m) - 0.4) ** 2


def kinect_depth_noise(depth_m: np.ndarray, rng: np.random.Generator, hole_fraction: float,
                       min_range_m: float, max_range_m: float, axial: bool = True) -> np.ndarray:
    """A noisy copy of depth image ``depth_m`` (m, 0 = no reading); the input is never modified.

    Valid pixels (depth > 0) get Gaussian noise of std :func:`kinect_axial_sigma_m` (when
    ``axial``); a pixel then outside [min_range_m, max_range_m] reads 0, and each pixel is
    independently a hole (reads 0) with probability ``hole_fraction``.

    Returns:
        float32 image of the same shape.

    Raises:
        ValueError: For a fraction outside [0, 1] or a range that is not 0 < min < max.
    """
    check_instance("rng", rng, np.random.Generator)
    check_number("hole_fraction", hole_fraction, ge=0, le=1)
    check_number("min_range_m", min_range_m, gt=0)
    check_number("max_range_m", max_range_m, gt=min_range_m)
    depth = np.array(depth_m, dtype=np.float64)  # a copy: the caller's image stays as it was
    valid = depth > 0  # NaN compares False: it reads 0 too
    if axial:
        depth = depth + kinect_axial_sigma_m(depth) * rng.standard_normal(depth.shape)
    # Range-checked after the cast to float32, so every nonzero output lies in range as returned.
    out = np.where(valid, depth, 0.0).astype(np.float32)
    wide = out.astype(np.float64)
    keep = (wide >= min_range_m) & (wide <= max_range_m)  # false for the zeros: min_range_m > 0
    if hole_fraction > 0:
        keep &= rng.random(depth.shape) >= hole_fraction
    return np.where(keep, out, np.float32(0.0))


class FrameDropper:
    """Repeats the last delivered camera frame instead of a new one with a given probability."""

    def __init__(self) -> None:
        self._last: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the last frame (at an episode's start): the next frame is always delivered."""
        self._last = None

    def __call__(self, frame: np.ndarray, rng: np.random.Generator, drop_prob: float) -> np.ndarray:
        """``frame``, or with probability ``drop_prob`` a copy of the last delivered frame.

        The first frame after construction or :meth:`reset` is always delivered. One ``rng.random()``
        is drawn per call once a frame was delivered, whatever ``drop_prob``.

        Raises:
            ValueError: For ``drop_prob`` outside [0, 1].
        """
        check_number("drop_prob", drop_prob, ge=0, le=1)
        if self._last is not None and rng.random() < drop_prob:
            return self._last.copy()
        self._last = np.array(frame, copy=True)  # a copy: the caller may reuse its buffer
        return frame
