"""The env step's fast paths (issue 33) give the floats of the numpy calls they replaced, bit for bit.

Each test holds a plain-float or leaner computation against the call it stands for: ``np.einsum`` for
the net contact force, ``np.clip`` and ``mean`` for single numbers and the IMU, the numpy selection of
the robot's pushing contacts, the per-corner stacks scan, the depth image's hit test, the warnings'
struct views and the seat log's per-physics-step copies.
"""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.envs.actions import check_action
from flipper_rl.envs.observation import _mean_rows
from flipper_rl.envs.seat_log import SeatLog
from flipper_rl.sim.contact_forces import contact_forces, net_force, pushing_on_robot
from flipper_rl.sim.divergence import _DIVERGED, physics_failed
from flipper_rl.sim.hull import apart, corner_stacks
from flipper_rl.sim.scalar import clip
from flipper_rl.sim.sensors import Imu, ImuSpec
from flipper_rl.sim.stability import StabilityMeter


def same(a, b) -> bool:
    """Bit for bit: the same bytes (NaN payloads and the signs of zeros included)."""
    return np.asarray(a).tobytes() == np.asarray(b).tobytes() and np.shape(a) == np.shape(b)


WIDE = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
SPECIAL = st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, -1e-300, 5e-324, 1e300])
FLOAT = st.one_of(WIDE, SPECIAL)
FINITE = st.one_of(WIDE, st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 5e-324]))
"""Values whose products and sums stay finite (a tolerance means something)."""


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 64).flatmap(lambda k: st.tuples(st.lists(st.lists(FINITE, min_size=3, max_size=3),
                                                               min_size=k, max_size=k),
                                                      st.lists(st.lists(FINITE, min_size=9, max_size=9),
                                                               min_size=k, max_size=k))))
def test_net_force_is_the_einsum(forces_frames):
    forces, frames = forces_frames
    expected = np.einsum("kj,kji->i", np.array(forces).reshape(-1, 3), np.array(frames).reshape(-1, 3, 3))
    # to rounding only: the sum is einsum's, in its order; whether the last bit matches too depends on how
    # this machine's numpy sums (no fused multiply-add on the 2-core EPYC, where benchmarks/step_trace.py
    # shows every step bit-identical), which a test on another machine must not presume
    scale = float(np.abs(np.array(forces)).sum() * (np.abs(np.array(frames)).max() if frames else 0.0))
    np.testing.assert_allclose(np.array(net_force(forces, frames)), expected, rtol=0, atol=1e-12 * scale + 1e-300)


def test_net_force_would_see_another_order():
    """Why net_force keeps einsum's order: summing the rows before the contacts gives other floats (which
    benchmarks/step_trace.py would show as changed steps)."""
    rng = np.random.default_rng(0)
    forces, frames = rng.standard_normal((8, 3)), rng.standard_normal((8, 3, 3))
    by_row = [sum(forces[k, j] * frames[k, j, i] for j in range(3) for k in range(8)) for i in range(3)]
    assert not same(np.array(by_row), np.einsum("kj,kji->i", forces, frames))


BOUNDS = st.sampled_from([(-1.0, 1.0), (0.0, 1.0), (-0.0, 0.0), (0.0, 0.0), (-2.5, -0.5), (-math.inf, 3.0)])


@settings(max_examples=1000, deadline=None)
@given(st.one_of(st.floats(), SPECIAL, st.sampled_from([-1.0, 1.0, -0.5, -2.5, 3.0])), BOUNDS)
def test_clip_is_numpys(x, bounds):
    lo, hi = bounds
    assert same(np.float64(clip(x, lo, hi)), np.clip(np.float64(x), lo, hi))
    assert same(np.float64(clip(np.float64(x), lo, hi)), np.clip(np.float64(x), lo, hi))


F32 = st.floats(width=32, allow_subnormal=True)


@settings(max_examples=500, deadline=None)
@given(st.lists(F32, min_size=24, max_size=24))
def test_the_imu_mean_is_numpys(values):
    stack = np.array(values, dtype=np.float32).reshape(4, 6)
    with np.errstate(all="ignore"):
        expected = stack.mean(axis=0).astype(np.float32)
        got = _mean_rows(stack.copy())
    assert got.dtype == np.float32 and same(got, expected)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(FLOAT, st.floats(-200, 200)), min_size=6, max_size=6), st.integers(0, 2**32 - 1))
def test_the_imu_reading_is_clipped_as_np_clip_does(truth, seed):
    imu = Imu(ImuSpec(gyro_range_rad_s=34.9, accel_range_mps2=156.9))
    truth = np.array(truth)
    got = imu.read(truth[:3], truth[3:], np.random.default_rng(seed))
    rng = np.random.default_rng(seed)
    raw = truth + imu._noise * rng.standard_normal(6)
    assert same(got, np.clip(raw, -imu._bounds, imu._bounds).astype(np.float32))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(FLOAT, st.floats(-3, 3)), min_size=2, max_size=2))
def test_an_action_is_clipped_as_np_clip_does(action):
    assert same(check_action(action), np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0))


GRID = st.sampled_from([-1.0, -0.5, 0.0, 1e-10, 0.5, 1.0])  # ties and near-ties within the tolerances
COORD = st.one_of(GRID, st.floats(-1, 1))


@settings(max_examples=1000, deadline=None)
@given(st.lists(st.tuples(COORD, COORD), min_size=1, max_size=14), st.sampled_from([0.0, 1e-9, 1e-3, 0.3]))
def test_apart_is_the_pairwise_test(points, tol):
    pts = sorted((x, y, i) for i, (x, y) in enumerate(points))
    pairwise = all(abs(a[0] - b[0]) > tol or abs(a[1] - b[1]) > tol
                   for k, a in enumerate(pts) for b in pts[k + 1:])
    assert apart(pts, tol) == pairwise
    if pairwise:  # then every corner's stack is the corner alone, as the full scan finds
        qx, qy = [p[0] for p in points], [p[1] for p in points]
        rows = [[x, y, 0.0] for x, y in points]
        assert corner_stacks(qx, qy, rows, list(range(len(points))), tol) == [[r] for r in rows]




@pytest.mark.parametrize("cone, condim", [("elliptic", 3), ("elliptic", 4), ("pyramidal", 3), ("elliptic", 1)])
def test_pushing_contacts_are_the_numpy_selection(tumbling_box, cone, condim):
    model, states = tumbling_box(cone, condim)
    meter = StabilityMeter(model)
    robot = np.array(meter._robot_geom)
    sign = np.array([-1.0, 1.0])
    seen = 0
    for data in states:
        kept, on_robot = pushing_on_robot(model, data, meter._robot_geom)
        if data.ncon == 0:
            assert kept == [] and on_robot == []
            continue
        flags = robot[data.contact.geom]
        candidates = np.flatnonzero(flags[:, 0] != flags[:, 1])
        local = contact_forces(model, data, candidates)
        pushing = local[:, 0] > 0
        expected = local[pushing] * sign[flags[candidates[pushing], 1].view(np.uint8)][:, None]
        assert kept == candidates[pushing].tolist()
        assert same(np.array(on_robot).reshape(-1, 3), expected)
        seen += len(kept)
    assert seen > 100


def test_the_depth_hit_test_keeps_what_the_geom_test_kept():
    """A ray reads geom -1 exactly where it reads -1, so the range test alone keeps the same pixels."""
    env = gym.make(flipper_rl.ENV_ID)
    env.reset(seed=0)
    base = env.unwrapped
    for k in range(40):
        env.step(np.array([0.5 * math.sin(k / 5), -0.3], np.float32))
        for cam in (base.front_cam, base.back_cam):
            image = cam.capture(base.data)
            hit = cam._geomid >= 0
            assert np.array_equal(hit, cam._dist >= 0)
            d, s = cam._dist, cam.spec
            expected = np.where(hit & (d >= s.min_range_m) & (d <= s.max_range_m), d, 0.0).astype(np.float32)
            assert same(image, expected.reshape(image.shape))
    env.close()


def test_physics_failed_reads_the_divergence_warnings():
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    data = mujoco.MjData(model)
    assert not physics_failed(data)
    for w in range(len(data.warning.number)):
        data.warning[w].number = 2
        assert physics_failed(data) == any(data.warning[int(d)].number > 0 for d in _DIVERGED) == (w in _DIVERGED)
        data.warning[w].number = 0


def test_the_seat_log_records_each_physics_step():
    """The log's rows are the seat's ten sensor values after every physics step, as a hook reading them
    anew each time sees them; detached, it records nothing more."""
    env = gym.make(flipper_rl.ENV_ID, robot="tracked-chair-cushion")
    env.reset(seed=4)
    base = env.unwrapped
    log = SeatLog()
    log.attach(base)
    lo = int(base.model.sensor("seat_accel").adr[0])
    seen = []
    base.physics_hooks.append(lambda e: seen.append(e.data.sensordata[lo:lo + 10].copy()))
    for _ in range(3):
        env.step(np.array([0.4, -0.2], np.float32))
    assert len(seen) == 3 * base.n_substeps and same(np.array(log._rows[1:]), np.array(seen))
    log.detach()
    env.step(np.zeros(2, np.float32))
    assert len(log._rows) == 1 + 3 * base.n_substeps and len(base.physics_hooks) == 1
    env.close()
