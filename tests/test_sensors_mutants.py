"""Sensor behaviour pinned by mutation testing (``scripts/mutation.py sensors``): inclusive depth range
limits, the ray cutoff reaching the far corners of the image, and the spec refusals' messages."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from flipper_rl.sim.sensors import DepthCamera, DepthCameraSpec, ImuSpec


def _facing_wall(distance_m: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A camera 1 m up looking along +x at a wide wall whose face is ``distance_m`` ahead."""
    xml = f"""
    <mujoco>
      <worldbody>
        <camera name="cam" pos="0 0 1" xyaxes="0 -1 0 0 0 1"/>
        <geom type="box" pos="{distance_m + 0.001} 0 1" size="0.001 6 4"/>
      </worldbody>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def test_small_target_in_the_image_corner_near_the_maximum_range_is_seen():
    """A target at z-depth 4.3 m on the ray of pixel (0, 0) is read there: that ray is 1.19 x longer
    than its z-depth (5.1 m), so the caster's distance cutoff must cover max range x the longest ray."""
    spec = DepthCameraSpec()
    z_m = 4.3
    left = z_m * np.tan(np.radians(spec.hfov_deg) / 2) * (1 - 1 / spec.width_px)  # world +y: image left
    up = z_m * np.tan(np.radians(spec.vfov_deg) / 2) * (1 - 1 / spec.height_px)
    xml = f"""
    <mujoco>
      <worldbody>
        <camera name="cam" pos="0 0 1" xyaxes="0 -1 0 0 0 1"/>
        <geom type="box" pos="{z_m + 0.001} {left} {1 + up}" size="0.001 0.04 0.04"/>
      </worldbody>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = DepthCamera(model, "cam", spec)
    depth = cam.capture(data)
    assert depth[0, 0] == pytest.approx(z_m, abs=1e-5)
    assert np.count_nonzero(depth) == 1
    for cutoff in (spec.max_range_m, spec.max_range_m / 1.19):  # cutoffs that ignore the ray's length
        cam._cutoff = cutoff
        assert cam.capture(data)[0, 0] == 0.0, "the check above would not notice a short cutoff"


@pytest.mark.parametrize("limit", ["min_range_m", "max_range_m"])
def test_depth_range_limits_are_inclusive(limit):
    """A surface exactly at ``min_range_m`` or ``max_range_m`` is read, not dropped as "no reading"."""
    model, data = _facing_wall(2.0)
    cam = DepthCamera(model, "cam")
    cam.capture(data)
    exact = float(cam._dist[0])  # the ray caster's own float64 distance of pixel (0, 0)
    other = {"min_range_m": 0.5, "max_range_m": 4.5}
    other[limit] = exact
    depth = DepthCamera(model, "cam", DepthCameraSpec(**other)).capture(data)
    assert depth[0, 0] == np.float32(exact)


def test_equal_min_and_max_range_is_refused_with_the_rule():
    with pytest.raises(ValueError, match=re.escape("min_range_m=2.0 with max_range_m=2.0; "
                                                   "allowed: min_range_m < max_range_m")):
        DepthCameraSpec(min_range_m=2.0, max_range_m=2.0)


@pytest.mark.parametrize("axis", ["gyro", "accel"])
def test_imu_noise_may_equal_its_range_but_not_exceed_it(axis):
    noise, full_scale = (("gyro_noise_std_rad_s", "gyro_range_rad_s") if axis == "gyro"
                         else ("accel_noise_std_mps2", "accel_range_mps2"))
    spec = ImuSpec(**{noise: 3.0, full_scale: 3.0})  # at most the range: accepted
    assert getattr(spec, noise) == getattr(spec, full_scale) == 3.0
    with pytest.raises(ValueError, match=re.escape(f"{noise}=3.5 exceeds {full_scale}=3.0; "
                                                   "allowed: at most the range")):
        ImuSpec(**{noise: 3.5, full_scale: 3.0})
