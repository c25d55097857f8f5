"""The MJCF model: compiles, steps every preset without MuJoCo warnings, belts really drive."""

import mujoco
import numpy as np
import pytest

from flipper_rl.sim.robot import BELT_SPEED_NOMINAL, CHASSIS_HEIGHT_M, RobotHandles
from flipper_rl.sim.scene import build_model
from flipper_rl.sim.terrain.stairs import PRESETS, StairDistribution, StairSpec


def _specs():
    rng = np.random.default_rng(0)
    return [*PRESETS.values(), *(StairDistribution().sample(rng) for _ in range(3))]


@pytest.mark.parametrize("spec", _specs(), ids=lambda s: f"{s.num_steps}x{s.rise_m:.2f}")
def test_every_scene_steps_without_warnings(spec):
    model = build_model(spec, 0.0025)
    data = mujoco.MjData(model)
    robot = RobotHandles(model, data)
    robot.place(0.0, 0.0, 0.0)
    robot.set_belt_speed(0.2)
    robot.set_flipper_targets(np.array([0.5, -0.2]))
    mujoco.mj_step(model, data, nstep=2000)
    assert all(w.number == 0 for w in data.warning), [
        (mujoco.mjtWarning(i).name, w.number) for i, w in enumerate(data.warning) if w.number
    ]
    assert np.all(np.isfinite(data.qpos))


def test_named_parts_and_mass():
    model = build_model(StairSpec())
    for name in ("front_flipper", "rear_flipper"):
        assert model.actuator(name).id >= 0 and model.joint(name).id >= 0
    for name in ("imu_gyro", "imu_accel"):
        assert model.sensor(name).id >= 0
    for name in ("front_depth", "back_depth", "chase"):
        assert model.camera(name).id >= 0
    assert model.body_subtreemass[model.body("chassis").id] == pytest.approx(84.0, abs=0.01)


def test_robot_rests_on_the_floor_and_belts_drive_at_their_speed():
    model = build_model(StairSpec(approach_m=5.0), 0.0025)
    data = mujoco.MjData(model)
    robot = RobotHandles(model, data)
    robot.place(0.0, 0.0, 0.0)
    robot.set_belt_speed(BELT_SPEED_NOMINAL)
    mujoco.mj_step(model, data, nstep=400)  # 1 s to get going
    x0 = robot.position[0]
    mujoco.mj_step(model, data, nstep=800)  # 2 s
    speed = (robot.position[0] - x0) / 2.0
    assert speed == pytest.approx(BELT_SPEED_NOMINAL, rel=0.05)
    assert robot.position[2] == pytest.approx(CHASSIS_HEIGHT_M, abs=0.005)
    assert abs(robot.position[1]) < 0.01


def test_flipper_servo_sign_and_speed_limit():
    model = build_model(StairSpec(approach_m=5.0), 0.0025)
    data = mujoco.MjData(model)
    robot = RobotHandles(model, data)
    robot.place(0.0, 0.0, 0.0)
    robot.set_flipper_targets(np.array([np.pi / 2, np.pi / 2]))
    mujoco.mj_step(model, data, nstep=200)  # 0.5 s
    angles = robot.flipper_angles_rad
    assert np.all(angles > 0.2), "positive target raises the flippers"
    assert np.all(angles < 0.75), "the servo is speed limited (about 1 rad/s)"
    # Positive = tip up: the front tip must be above the front pivot.
    tip = data.geom_xpos[model.geom("front_left_tip").id]
    pivot = data.geom_xpos[model.geom("front_left_pivot").id]
    assert tip[2] > pivot[2] + 0.1
