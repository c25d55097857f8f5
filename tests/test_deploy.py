"""The on-robot runtime: it imports no torch or MuJoCo, resamples real depth images, averages IMU samples by
their stamps, acts as the torch policy on the env's own observations, and holds, then goes safe, on late,
missing or bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.deploy import CameraModel, ContractError, DepthResampler, ImuAverager, Runtime, RuntimeConfig

POLICY_GRID = {"width_px": 34, "height_px": 34, "hfov_deg": 57.0, "vfov_deg": 43.0, "min_range_m": 0.5,
               "max_range_m": 4.5}


def test_the_runtime_runs_with_torch_and_mujoco_unimportable(exported_small):
    model = exported_small["actor-2d"][1]
    code = ("import sys\nfor m in ('torch', 'mujoco'):\n    sys.modules[m] = None\n"
            "import numpy as np\nfrom flipper_rl.deploy import Runtime\n"
            f"rt = Runtime({str(model)!r})\n"
            "rt.depth('front', np.full((34, 34), 2.0, np.float32), 0.0)\n"
            "rt.depth('back', np.full((34, 34), 2.0, np.float32), 0.0)\n"
            "rt.imu(0.0, [0, 0, 0], [0, 0, 9.81]); rt.joints(0.0, 0.0, 0.0)\n"
            "c = rt.step(0.0)\nprint(c.status, c.command.shape, sys.modules['torch'], 'gymnasium' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ok", "(2,)", "None", "False"]


# --- depth resampling -------------------------------------------------------------------------------

def test_the_policy_grid_itself_passes_through_unchanged():
    image = np.random.default_rng(0).uniform(0.5, 4.5, (34, 34)).astype(np.float32)
    assert np.array_equal(DepthResampler(CameraModel(), POLICY_GRID)(image), image)


def test_a_finer_camera_of_the_same_view_gives_each_pixel_centre():
    fine = np.kron(np.arange(34 * 34, dtype=np.float32).reshape(34, 34) % 4 + 1.0, np.ones((3, 3), np.float32))
    out = DepthResampler(CameraModel(102, 102, 57.0, 43.0), POLICY_GRID)(fine)
    np.testing.assert_array_equal(out, fine[1::3, 1::3])


def test_rows_run_top_down_and_columns_left_to_right():
    """A wider camera: the policy's top-left pixel looks up-left of the centre, into the camera's top-left part."""
    cam = CameraModel(424, 240, 87.0, 58.0, depth_scale_m=0.001)
    image = np.full((240, 424), 3000, np.uint16)
    image[:120, :212] = 1000  # top-left quadrant at 1 m
    out = DepthResampler(cam, POLICY_GRID)(image)
    assert out[0, 0] == pytest.approx(1.0) and out[-1, -1] == pytest.approx(3.0)
    assert out[0, -1] == pytest.approx(3.0) and out[-1, 0] == pytest.approx(3.0)


def test_no_reading_out_of_range_nan_and_outside_the_image_become_zero():
    image = np.full((34, 34), 2.0, np.float32)
    image[0, 0], image[0, 1], image[0, 2], image[0, 3], image[0, 4] = np.nan, np.inf, 0.3, 5.0, 0.0
    out = DepthResampler(CameraModel(), POLICY_GRID)(image)
    assert out[0, :5].tolist() == [0.0] * 5 and out[1, 0] == 2.0
    narrow = DepthResampler(CameraModel(40, 40, 30.0, 30.0), POLICY_GRID)(np.full((40, 40), 2.0, np.float32))
    assert narrow[17, 0] == 0.0 and narrow[17, 17] == 2.0  # the camera sees less than the policy did


def test_the_median_method_ignores_speckle_and_needs_enough_valid_pixels():
    image = np.full((102, 102), 2.0, np.float32)
    image[::3, ::3] = 4.4  # a flying pixel in every 3 x 3 footprint
    image[1::3, 1::3] = 0.0  # and a hole at every footprint's centre
    cam = dict(width_px=102, height_px=102, hfov_deg=57.0, vfov_deg=43.0)
    assert np.all(DepthResampler(CameraModel(**cam, method="median"), POLICY_GRID)(image) == 2.0)
    assert np.all(DepthResampler(CameraModel(**cam), POLICY_GRID)(image) == 0.0)  # nearest: the centres
    sparse = np.zeros((102, 102), np.float32)
    sparse[::3, ::3] = 2.0  # 1 valid pixel in 9 per footprint
    out = DepthResampler(CameraModel(102, 102, 57.0, 43.0, method="median", min_valid_fraction=0.5), POLICY_GRID)
    assert np.all(out(sparse) == 0.0)


@pytest.mark.parametrize("method", ["nearest", "median"])
def test_an_off_centre_principal_point_shifts_the_sampled_columns_and_rows(method):
    """A 3x finer camera of the same view: policy pixel (i, j) samples camera pixel (3i + 1, 3j + 1) about a
    centred principal point; cx 2 px right and cy 1 px down of the centre move it to (3i + 2, 3j + 3), the
    last column off the image (camera column 102)."""
    cols, rows = np.meshgrid(np.arange(102), np.arange(102))
    image = 1.0 + cols * 0.01 + rows * 0.0001  # each pixel's value names it, all in range
    camera = dict(width_px=102, height_px=102, hfov_deg=57.0, vfov_deg=43.0, method=method)
    centred = DepthResampler(CameraModel(**camera), POLICY_GRID)(image)
    shifted = DepthResampler(CameraModel(**camera, cx_px=53.0, cy_px=52.0), POLICY_GRID)(image)
    if method == "nearest":
        np.testing.assert_array_equal(centred, image[1::3, 1::3].astype(np.float32))
        np.testing.assert_array_equal(shifted[:, :33], image[2::3, 3::3].astype(np.float32))
        assert np.all(shifted[:, 33] == 0.0)
    else:  # each 3 x 3 footprint moves alike (those at the right and bottom edges lose pixels off the image)
        np.testing.assert_allclose(shifted[:33, :33], centred[:33, :33] + np.float32(2 * 0.01 + 1 * 0.0001), atol=1e-6)
    explicit = DepthResampler(CameraModel(**camera, cx_px=51.0, cy_px=51.0), POLICY_GRID)(image)
    np.testing.assert_array_equal(explicit, centred)  # the centre given is the centre


def test_a_wrong_image_shape_and_bad_camera_values_are_refused():
    with pytest.raises(ValueError, match="34 x 34"):
        DepthResampler(CameraModel(), POLICY_GRID)(np.zeros((34, 35)))
    with pytest.raises(ValueError, match="method"):
        CameraModel(method="bilinear")
    with pytest.raises(ValueError, match="hfov_deg"):
        CameraModel(hfov_deg=180.0)
    with pytest.raises(ValueError, match="cx_px=-1.0 is out of range"):
        CameraModel(cx_px=-1.0)
    with pytest.raises(ValueError, match="cy_px=nan is not finite"):
        CameraModel(cy_px=float("nan"))
    with pytest.raises(ValueError, match=r"cx_px=34.5 is outside the image; allowed: 0 to width_px \(34\)"):
        CameraModel(cx_px=34.5)


@settings(max_examples=40, deadline=None)
@given(width=st.integers(34, 700), height=st.integers(34, 500), hfov=st.floats(57.0, 120.0),
       vfov=st.floats(43.0, 100.0), depth_mm=st.integers(0, 10_000))
def test_a_flat_wall_reads_its_depth_everywhere_on_any_wider_camera(width, height, hfov, vfov, depth_mm):
    """A camera that sees at least the policy's view: every policy pixel lands inside it; in range the
    depth survives exactly (to the millimetre), out of range it is no reading."""
    out = DepthResampler(CameraModel(width, height, hfov, vfov, depth_scale_m=0.001), POLICY_GRID)(
        np.full((height, width), depth_mm, np.uint16))
    metres = np.float32(depth_mm) * np.float32(0.001)
    expected = metres if 0.5 <= metres <= 4.5 else 0.0
    assert np.all(out == np.float32(expected))


# --- IMU ------------------------------------------------------------------------------------------------

def test_period_mean_weighs_samples_by_time_and_rejects_bad_ones():
    imu = ImuAverager("period_mean")
    for i in range(1, 101):  # 400 Hz over (0, 0.25]
        imu.add(i * 0.0025, [i, 0, 0], [0, 0, 9.81])
    first = imu.reading(None, 0.25)
    assert first[0] == pytest.approx(50.5) and first[5] == pytest.approx(9.81)
    imu.add(0.26, [1, 0, 0], [0, 0, 0])  # stands for (0.25, 0.26]
    imu.add(0.5, [3, 0, 0], [0, 0, 0])  # stands for (0.26, 0.5]
    assert not imu.add(0.3, [np.nan, 0, 0], [0, 0, 0]) and not imu.add(0.2, [0, 0, 0], [0, 0, 0])
    assert imu.rejected == 2
    second = imu.reading(0.25, 0.5)
    assert second[0] == pytest.approx((1 * 0.01 + 3 * 0.24) / 0.25)
    assert imu.reading(0.5, 0.75) is None  # stale: nothing in the period
    with pytest.raises(ValueError, match="three numbers"):
        imu.add(1.0, [0, 0], [0, 0, 9.81])


def test_latest_mode_takes_the_newest_sample():
    imu = ImuAverager("latest")
    imu.add(0.1, [1, 2, 3], [4, 5, 6])
    imu.add(0.2, [7, 8, 9], [1, 2, 3])
    assert imu.reading(None, 0.25).tolist() == [7, 8, 9, 1, 2, 3]


# --- the runtime ---------------------------------------------------------------------------------------

def _observations(steps: int, seed: int = 0):
    from flipper_rl.control.reference import make_controller

    env = gym.make(flipper_rl.ENV_ID, proprioception=True)
    controller = make_controller("scripted", seed)
    controller.reset(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        out.append((obs, env.unwrapped.latest_imu, env.unwrapped.robot.flipper_angles_rad.copy()))
        obs, *_ = env.step(controller.act(obs, env.unwrapped))
    env.close()
    return out


def _feed(rt: Runtime, obs, imu, angles, t: float) -> None:
    rt.depth("front", obs["front_depth"][-1], t)
    rt.depth("back", obs["back_depth"][-1], t)
    rt.imu(t, imu[:3], imu[3:])
    rt.joints(t, *angles)


def _drive_on_env_readings(model, policy, env, seed: int, steps: int) -> list:
    """The runtime fed the env's own readings each control step and driving the env with its actions:
    every step's command, each checked to be "ok" with the torch policy's action on the env's observation."""
    rt = Runtime(model, config=RuntimeConfig(imu_mode="latest"))
    getattr(policy, "reset", lambda: None)()
    obs, _ = env.reset(seed=seed)
    base, commands = env.unwrapped, []
    for k in range(steps):
        t = k * 0.25
        _feed(rt, obs, base.latest_imu, base.robot.flipper_angles_rad, t)
        command = rt.step(t)
        assert command.status == "ok"
        assert np.max(np.abs(command.action - policy(obs))) <= 1e-5
        commands.append(command)
        obs, *_ = env.step(command.action)
    env.close()
    return commands


@pytest.mark.parametrize("kind", ("actor-2d", "recurrent", "actor-3d"))
def test_on_the_envs_own_readings_the_runtime_acts_as_the_policy(exported_small, kind):
    """Frame stacks, IMU averaging and the previous action rebuilt by the runtime equal the env's observation:
    the actions equal the torch policy's (the actions fed back are the runtime's)."""
    policy, model, _ = exported_small[kind]
    env = gym.make(flipper_rl.ENV_ID, proprioception=True)
    for command in _drive_on_env_readings(model, policy, env, seed=2, steps=15):
        np.testing.assert_allclose(command.command, command.action * np.pi / 2, atol=1e-6)


def test_the_discrete_runtime_moves_its_targets_step_by_step(exported_small):
    policy, model, contract = exported_small["q"]
    rt = Runtime(model, config=RuntimeConfig(imu_mode="latest"))
    step = contract["discrete"]["step_rad"]
    targets = np.zeros(2)
    from flipper_rl.envs.discrete import MOVES

    for k, (obs, imu, angles) in enumerate(_observations(8)):
        _feed(rt, obs, imu, angles, k * 0.25)
        command = rt.step(k * 0.25)
        targets = np.clip(targets + np.asarray(MOVES[policy(obs)]) * step, -np.pi / 2, np.pi / 2)
        np.testing.assert_allclose(command.command, targets, atol=1e-6)


def test_a_missing_camera_holds_then_goes_safe_and_stays_safe_until_reset(exported_small):
    model = exported_small["actor-2d"][1]
    rt = Runtime(model, config=RuntimeConfig(imu_mode="latest", depth_timeout_s=0.1, safe_after_s=0.5,
                                             safe_flippers_rad=(0.2, -0.2)))
    readings = _observations(8)
    statuses = []
    for k, (obs, imu, angles) in enumerate(readings):
        t = k * 0.25
        if 2 <= k <= 4:  # the front camera stops sending for three steps
            rt.depth("back", obs["back_depth"][-1], t)
            rt.imu(t, imu[:3], imu[3:])
            rt.joints(t, *angles)
        else:
            _feed(rt, obs, imu, angles, t)
        statuses.append(rt.step(t))
    assert [c.status for c in statuses] == ["ok", "ok", "hold", "hold", "safe", "safe", "safe", "safe"]
    hold, safe = statuses[2], statuses[4]
    np.testing.assert_array_equal(hold.command, statuses[1].command)
    assert not hold.drive and "front depth" in hold.reason  # a hold stops the belts (F8)
    assert not safe.drive and safe.command.tolist() == pytest.approx([0.2, -0.2])
    assert "latched" in statuses[-1].reason
    rt.reset()
    _feed(rt, *readings[0], 10.0)
    assert rt.step(10.0).status == "ok"


def test_without_latching_the_runtime_drives_again_once_inputs_recover(exported_small):
    rt = Runtime(exported_small["actor-2d"][1], config=RuntimeConfig(safe_after_s=0.0, latch_safe=False))
    (obs, imu, angles), = _observations(1)
    _feed(rt, obs, imu, angles, 0.0)
    assert rt.step(0.0).status == "ok"
    rt.depth("front", obs["front_depth"][-1], 0.25)
    rt.depth("back", obs["back_depth"][-1], 0.25)
    rt.joints(0.25, *angles)
    stale = rt.step(0.25)  # no IMU sample in (0, 0.25]
    assert stale.status == "safe" and "IMU" in stale.reason and not stale.drive
    np.testing.assert_allclose(stale.command, angles, atol=1e-6)  # flippers held where they are
    _feed(rt, obs, imu, angles, 0.5)
    assert rt.step(0.5).status == "ok"


def test_nan_inputs_are_rejected_and_a_first_step_without_encoders_does_not_drive(exported_small):
    rt = Runtime(exported_small["actor-2d"][1])
    (obs, imu, angles), = _observations(1)
    rt.depth("front", obs["front_depth"][-1], 0.0)
    rt.depth("back", obs["back_depth"][-1], 0.0)
    assert not rt.imu(0.0, [np.nan, 0, 0], imu[3:])
    assert not rt.joints(0.0, np.nan, 0.0)
    first = rt.step(0.0)
    assert first.status == "hold" and not first.drive and "encoders" in first.reason and "IMU" in first.reason
    with pytest.raises(ValueError, match="camera"):
        rt.depth("left", obs["front_depth"][-1], 0.0)


def test_a_directory_that_is_not_an_exported_model_is_refused(tmp_path, exported_small):
    with pytest.raises(ContractError, match="no contract.json"):
        Runtime(tmp_path)
    contract = json.loads((exported_small["actor-2d"][1] / "contract.json").read_text())
    (tmp_path / "contract.json").write_text(json.dumps({**contract, "format": "other/9"}))
    with pytest.raises(ContractError, match="format"):
        Runtime(tmp_path)
    (tmp_path / "contract.json").write_text(json.dumps(contract))
    with pytest.raises(ContractError, match="policy.onnx"):
        Runtime(tmp_path)


def test_the_deployed_controller_drives_the_sim_from_a_real_cameras_images(exported_small):
    from flipper_rl.control.deployed import DeployedController
    from flipper_rl.sim.sensors import RobotCameraSpec

    controller = DeployedController(exported_small["actor-2d"][1], camera=RobotCameraSpec(width_px=64, height_px=48))
    env = gym.wrappers.TimeLimit(gym.make(flipper_rl.ENV_ID, **controller.env_kwargs).unwrapped, 6)
    from flipper_rl.control.evaluation import run_episode

    seen = []
    controller.listeners.append(seen.append)
    result = run_episode(env, controller, seed=0)
    assert result.steps == 6 and {c.status for c in controller.commands} == {"ok"}
    imu = [m for m in seen if m.kind == "imu"]
    assert len(imu) == 1 + 5 * 100  # t = 0, then every physics step (400 Hz) of 5 control steps
    assert {m.data["image"].shape for m in seen if m.kind == "depth"} == {(48, 64)}


def test_the_bridges_imu_runs_at_400_hz_whatever_the_physics_step(exported_small):
    from flipper_rl.control.deployed import DeployedController, SimSensorBridge
    from flipper_rl.control.evaluation import run_episode
    from flipper_rl.sim.sensors import RobotCameraSpec

    controller = DeployedController(exported_small["actor-2d"][1], camera=RobotCameraSpec(width_px=64, height_px=48))
    env = gym.make(flipper_rl.ENV_ID, **controller.env_kwargs, physics_dt_s=0.00125).unwrapped
    seen = []
    controller.listeners.append(seen.append)
    run_episode(gym.wrappers.TimeLimit(env, 6), controller, seed=0)
    stamps = np.array([m.stamp_ns for m in seen if m.kind == "imu"])
    assert len(stamps) == 1 + 5 * 100 and set(np.diff(stamps)) == {2_500_000}  # every other 1.25 ms step
    for bad in (0.0, -400.0, math.inf, math.nan, 1e300, "400"):
        with pytest.raises(ValueError, match=r"imu_hz=.* allowed: > 0 and <= 100000$"):
            SimSensorBridge(imu_hz=bad)


def test_when_the_runtime_holds_the_simulated_belts_stop(exported_small):
    """A dead camera makes the runtime hold ("the belts stop"): the sim bridge plays the belt driver, so
    the chair stops where it was, and drives again once the runtime does."""
    from flipper_rl.control.deployed import DeployedController
    from flipper_rl.control.evaluation import run_episode

    controller = DeployedController(exported_small["actor-2d"][1])
    live = controller.bridge.control_instant
    dead = range(2, 6)  # control steps with no front depth frame, on the flat before the flight
    controller.bridge.control_instant = lambda env, obs, step: [
        m for m in live(env, obs, step) if not (step in dead and m.kind == "depth" and m.data["camera"] == "front")]
    env = gym.wrappers.TimeLimit(gym.make(flipper_rl.ENV_ID, **controller.env_kwargs).unwrapped, 12)
    x = []
    run_episode(env, controller, seed=0, on_step=lambda *_: x.append(float(env.unwrapped.robot.position[0])))
    status = [c.status for c in controller.commands]
    holds = [i for i, s in enumerate(status) if s == "hold"]
    assert len(holds) >= 2 and holds == list(range(holds[0], holds[-1] + 1)) and "safe" not in status
    moved = [x[i] - x[i - 1] for i in range(1, len(x))]  # moved[i - 1]: during step i
    # at rest from the second held step on; driving before the holds and again after them
    assert all(abs(moved[i - 1]) < 0.1 * moved[0] for i in holds[1:]), (status, moved)
    assert moved[holds[-1] + 1] > 0.3 * moved[0], (status, moved)


def test_a_policy_of_the_passenger_chair_exports_its_robot_and_levers(exported_levers):
    """A run of flipper_rl/PassengerChair-v0 stores neither robot nor levers: the contract takes them from the
    id, and the proprioception is the env's (flipper angles and the previous flipper targets only)."""
    _, _, contract = exported_levers
    assert contract["robot"]["name"] == "tracked-chair-cushion"
    names = [c["name"] for c in contract["outputs"][1]["components"]]
    assert names == ["front_flipper_target", "rear_flipper_target", "seat_pitch_target", "belt_speed"]
    proprio = next(i for i in contract["inputs"] if i["role"] == "proprio")
    assert proprio["shape"] == [-1, 4] and contract["env_kwargs"]["actions"] == ["flippers", "seat", "speed"]


def test_on_the_passenger_chairs_readings_the_runtime_acts_as_the_policy(exported_levers):
    """Every lever: the runtime feeds back the previous flipper targets (not the seat's or the speed's) as
    the env does, so its actions equal the torch policy's on the env's own readings."""
    policy, model, _ = exported_levers
    env = gym.make("flipper_rl/PassengerChair-v0", terrain="stairs-down-heldout")
    assert all(c.action.shape == (4,) for c in _drive_on_env_readings(model, policy, env, seed=3, steps=10))
