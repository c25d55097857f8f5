"""The uint8 depth codec: exact "no reading" marker, rounding, saturation and dtype independence."""

from __future__ import annotations

import numpy as np

from flipper_rl.depth_codec import DEPTH_MAX_M, DEPTH_STEP_M, decode_depth, encode_depth


def _half_step_boundaries() -> np.ndarray:
    """float32 depths at and next to every code's rounding boundary, where float32 and float64 products differ."""
    mid = ((np.arange(255) + 0.5) * DEPTH_STEP_M).astype(np.float32)
    return np.concatenate([np.nextafter(mid, np.float32(-1)), mid, np.nextafter(mid, np.float32(9))])


def test_no_reading_stays_exactly_zero():
    codes = encode_depth(np.zeros((2, 3), np.float32))
    assert codes.dtype == np.uint8 and codes.shape == (2, 3)
    assert not codes.any()
    assert decode_depth(codes).dtype == np.float32
    assert not decode_depth(codes).any()


def test_codes_are_nearest_steps_and_round_trip_within_half_a_step():
    depth = np.linspace(0.0, DEPTH_MAX_M, 1001, dtype=np.float32)
    codes = encode_depth(depth)
    assert codes.dtype == np.uint8
    assert codes[0] == 0 and codes[-1] == 255
    # the nearest code, computed independently of the codec's float32 arithmetic
    expected = np.floor(depth.astype(np.float64) / DEPTH_STEP_M + 0.5)
    assert np.abs(codes.astype(np.int64) - expected).max() <= 1  # ties may go either way
    assert (codes == expected).mean() > 0.99
    err = np.abs(decode_depth(codes).astype(np.float64) - depth)
    assert err.max() <= DEPTH_STEP_M / 2 + 1e-6


def test_out_of_range_depths_saturate_instead_of_wrapping():
    # a wrapped code would turn a far reading into "no reading" (0) or a near one into a far one
    depth = np.array([-1.0, -0.02, DEPTH_MAX_M + DEPTH_STEP_M * 0.6, DEPTH_MAX_M + 0.1, 10.0, 1e4], np.float32)
    np.testing.assert_array_equal(encode_depth(depth), [0, 0, 255, 255, 255, 255])


def test_float64_depths_get_the_codes_of_the_same_float32_frame():
    # live observations may arrive as float64 copies of the env's float32 frames: acting and
    # training must see identical codes, also at rounding boundaries
    frame = _half_step_boundaries()
    np.testing.assert_array_equal(encode_depth(frame.astype(np.float64)), encode_depth(frame))
    np.testing.assert_array_equal(encode_depth(frame.tolist()), encode_depth(frame))
