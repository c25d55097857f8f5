"""Depth cameras and IMU."""

import mujoco
import numpy as np
import pytest

from flipper_rl.robot import CHASSIS_HEIGHT_M, RobotHandles
from flipper_rl.scene import build_model
from flipper_rl.sensors import DepthCamera, DepthCameraSpec, Imu
from flipper_rl.terrain import StairSpec


@pytest.fixture()
def scene():
    model = build_model(StairSpec())
    data = mujoco.MjData(model)
    robot = RobotHandles(model, data)
    robot.place(0.0, 0.0, 0.0)
    mujoco.mj_forward(model, data)
    return model, data


def test_back_camera_z_depth_on_flat_floor(scene):
    model, data = scene
    depth = DepthCamera(model, "back_depth").capture(data)
    assert depth.shape == (34, 34) and depth.dtype == np.float32
    # The optical axis meets the floor at height h / sin(tilt) along the axis.
    h = CHASSIS_HEIGHT_M + 0.5
    centre = depth[16:18, 16:18].mean()
    assert centre == pytest.approx(h / np.sin(np.radians(20)), rel=0.03)
    # Floor: rows nearer the bottom of the image are nearer the robot.
    assert np.all(np.diff(depth[:, 17][depth[:, 17] > 0]) < 0)


def test_front_camera_sees_the_stairs_nearer_than_the_floor_would_be(scene):
    model, data = scene
    front = DepthCamera(model, "front_depth").capture(data)
    back = DepthCamera(model, "back_depth").capture(data)
    assert front[:10].mean() < back[:10][back[:10] > 0].mean() - 0.5


def test_out_of_range_pixels_read_zero(scene):
    model, data = scene
    near = DepthCamera(model, "back_depth", DepthCameraSpec(min_range_m=2.0)).capture(data)
    far = DepthCamera(model, "back_depth", DepthCameraSpec(max_range_m=1.0)).capture(data)
    assert np.any(near == 0) and np.all((near == 0) | (near >= 2.0))
    assert np.any(far == 0) and np.all(far <= 1.0)


def test_depth_matches_opengl_rendering(scene):
    model, data = scene
    try:
        renderer = mujoco.Renderer(model, 34, 34)
    except Exception as exc:  # no OpenGL on this machine
        pytest.skip(f"no OpenGL context: {exc}")
    renderer.enable_depth_rendering()
    option = mujoco.MjvOption()
    option.geomgroup[:] = [1, 0, 0, 0, 0, 0]
    renderer.update_scene(data, camera="back_depth", scene_option=option)
    gl = renderer.render()
    # The MJCF camera has fovy 43 deg and a square image: same field both ways.
    ray = DepthCamera(model, "back_depth", DepthCameraSpec(hfov_deg=43.0, vfov_deg=43.0)).capture(data)
    valid = ray > 0
    assert np.median(np.abs(gl[valid] - ray[valid])) < 0.01


def test_imu_noise_is_seeded_and_level_reading_is_gravity():
    imu = Imu()
    a = imu.read(np.zeros(3), np.array([0, 0, 9.81]), np.random.default_rng(3))
    b = imu.read(np.zeros(3), np.array([0, 0, 9.81]), np.random.default_rng(3))
    assert np.array_equal(a, b)
    assert a[5] == pytest.approx(9.81, abs=0.5)
    big = imu.read(np.full(3, 1e6), np.full(3, 1e6), np.random.default_rng(0))
    assert np.all(big <= imu.spec.bounds)
