"""Compact storage of depth images: metres <-> uint8 codes.

The depth cameras report metres in ``[0, DEPTH_MAX_M]`` with 0 meaning "no
reading" (closer than the minimum range, beyond the maximum range, or no hit),
as a Kinect does. Replay memories store depth as uint8 codes
``round(depth_m / DEPTH_MAX_M * 255)``: a step of 4.5 m / 255 = 17.6 mm, so the
largest error a stored frame carries is 8.8 mm. Code 0 stays exactly 0 m, so the
"no reading" marker survives the round trip. The agents quantize live
observations with the same codec before acting so that training and acting see
identical inputs.
"""

from __future__ import annotations

import numpy as np

DEPTH_MIN_M = 0.5
"""Kinect minimum range (m): nearer surfaces give 0."""
DEPTH_MAX_M = 4.5
"""Kinect maximum range (m): farther surfaces give 0."""
DEPTH_STEP_M = DEPTH_MAX_M / 255.0
"""Quantization step of the uint8 code (m)."""

_SCALE = np.float32(255.0 / DEPTH_MAX_M)
_INV_SCALE = np.float32(DEPTH_MAX_M / 255.0)


def encode_depth(depth_m: np.ndarray) -> np.ndarray:
    """Metres (any float array in [0, DEPTH_MAX_M]) to uint8 codes of the same shape."""
    codes = np.rint(np.asarray(depth_m, dtype=np.float32) * _SCALE)
    return np.clip(codes, 0, 255).astype(np.uint8)


def decode_depth(codes: np.ndarray) -> np.ndarray:
    """uint8 codes to float32 metres of the same shape."""
    return np.asarray(codes, dtype=np.uint8).astype(np.float32) * _INV_SCALE
