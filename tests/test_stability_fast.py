"""The tip-over margin's fast paths (issue 33) give the figures of the computation they replaced, bit for bit.

The reference below is that computation as it was (commit 3b04ee7): a hull on numpy input, the stacks
found by a numpy broadcast, a support's extent by numpy reductions, each contact's force asked of
``mj_contactForce``, and each margin sizing its support anew.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flipper_rl.sim.contact_forces import contact_forces
from flipper_rl.sim.hull import hull_2d
from flipper_rl.sim.stability import StabilityMeter, force_angle_margin_rad


# --- the reference -----------------------------------------------------------------------
def ref_hull_2d(q: np.ndarray, tol: float) -> list[int]:
    pts = sorted(zip(q[:, 0].tolist(), q[:, 1].tolist(), range(len(q)), strict=True))

    def chain(seq):
        out = []
        for p in seq:
            x, y = p[0], p[1]
            while len(out) >= 2:
                (ox, oy, _), (ax, ay, _) = out[-2], out[-1]
                if (ax - ox) * (y - oy) - (ay - oy) * (x - ox) > 0:
                    break
                out.pop()
            out.append(p)
        return out

    def apart(a, b) -> bool:
        return abs(a[0] - b[0]) > tol or abs(a[1] - b[1]) > tol

    corners = []
    for p in chain(pts)[:-1] + chain(reversed(pts))[:-1]:
        if not corners or apart(p, corners[-1]):
            corners.append(p)
    while len(corners) > 1 and not apart(corners[-1], corners[0]):
        corners.pop()
    if len(corners) <= 1:
        return [pts[0][2]]
    removed = True
    while removed and len(corners) > 2:
        removed, k = False, 0
        while len(corners) > 2 and k < len(corners):
            (px, py, _), (vx, vy, _), (nx, ny, _) = corners[k - 1], corners[k], corners[(k + 1) % len(corners)]
            ex, ey = nx - px, ny - py
            base = math.hypot(ex, ey)
            if (base > tol and (vx - px) * ey - (vy - py) * ex <= tol * base
                    and 0 < (vx - px) * ex + (vy - py) * ey < base * base):
                corners.pop(k)
                removed, k = True, max(k - 1, 0)
            else:
                k += 1
    return [c[2] for c in corners]


def ref_axis_angle_rad(p: list[float], n: list[float], f: tuple[float, float, float], on_com: float) -> float:
    (px, py, pz), (fx, fy, fz) = p, f
    ax, ay, az = n[0] - px, n[1] - py, n[2] - pz
    n_a = math.sqrt(ax * ax + ay * ay + az * az)
    if n_a == 0:
        return math.inf
    ax, ay, az = ax / n_a, ay / n_a, az / n_a
    d = px * ax + py * ay + pz * az
    lx, ly, lz = px - d * ax, py - d * ay, pz - d * az
    if lx * lx + ly * ly + lz * lz <= on_com:
        return 0.0
    e = fx * ax + fy * ay + fz * az
    gx, gy, gz = fx - e * ax, fy - e * ay, fz - e * az
    sin = -((gy * lz - gz * ly) * ax + (gz * lx - gx * lz) * ay + (gx * ly - gy * lx) * az)
    if abs(sin) <= 1e-12 * math.sqrt((gx * gx + gy * gy + gz * gz) * (lx * lx + ly * ly + lz * lz)):
        sin = 0.0
    return math.atan2(sin, gx * lx + gy * ly + gz * lz)


def ref_margin(points: np.ndarray, com: np.ndarray, force: np.ndarray) -> float:
    fx, fy, fz = force.tolist()
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    fx, fy, fz = fx / norm, fy / norm, fz / norm
    if abs(fx) < 0.9:
        ux, uy, uz = 0.0, fz, -fy
    else:
        ux, uy, uz = -fz, 0.0, fx
    n_u = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / n_u, uy / n_u, uz / n_u
    vx, vy, vz = -fy * uz + fz * uy, -fz * ux + fx * uz, -fx * uy + fy * ux
    rel = points - com
    q = rel @ np.array([[ux, vx], [uy, vy], [uz, vz]])
    rows = rel.tolist()
    size = max(float(np.abs(rel).max()), 1e-5 * float(np.abs(com).max())) or np.finfo(float).tiny
    tol = 1e-9 * size
    hull = ref_hull_2d(q, tol)
    on_com = tol * tol
    if len(hull) == 1:
        worst = 0.0
        for px, py, pz in rows:
            if px * px + py * py + pz * pz <= on_com:
                continue
            cx, cy, cz = fy * pz - fz * py, fz * px - fx * pz, fx * py - fy * px
            worst = max(worst, math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), fx * px + fy * py + fz * pz))
        return -worst
    near = np.abs(q[:, None, :] - q[hull][None, :, :]).max(axis=2) <= tol
    if near.sum() == len(hull):
        stacks = [[rows[c]] for c in hull]
    else:
        stacks = []
        for flags in near.T.tolist():
            stack: list[list[float]] = []
            for i, flag in enumerate(flags):
                if flag and all(max(abs(a - b) for a, b in zip(rows[i], s, strict=True)) > tol for s in stack):
                    stack.append(rows[i])
            stacks.append(stack)
    best = math.inf
    m = len(hull)
    for k in range(m):
        for p in stacks[k]:
            for n in stacks[(k + 1) % m]:
                best = min(best, ref_axis_angle_rad(p, n, (fx, fy, fz), on_com))
    return best


def ref_measure(meter: StabilityMeter, data: mujoco.MjData) -> tuple[float, float, int]:
    nan = float("nan")
    if data.ncon == 0:
        return nan, nan, 0
    contact = data.contact
    robot = np.array(meter._robot_geom)[contact.geom]
    candidates = np.flatnonzero(robot[:, 0] != robot[:, 1])
    buf, rows = np.zeros(6), []
    for i in candidates.tolist():
        mujoco.mj_contactForce(meter.model, data, i, buf)
        rows.append(buf.tolist())
    local = np.array(rows).reshape(-1, 6)
    pushing = local[:, 0] > 0
    kept = candidates[pushing]
    if len(kept) == 0:
        return nan, nan, 0
    on_robot = local[pushing, :3] * np.where(robot[kept, 1], 1.0, -1.0)[:, None]
    f_contact = np.einsum("kj,kji->i", on_robot, contact.frame[kept].reshape(-1, 3, 3))
    points = np.array(list(dict.fromkeys(map(tuple, contact.pos[kept].tolist()))))
    com = data.subtree_com[meter.root_id]
    weight = meter.mass_kg * meter.model.opt.gravity
    static = ref_margin(points, com, weight / np.abs(weight).max()) if np.any(weight) else nan
    dynamic = ref_margin(points, com, -f_contact / np.abs(f_contact).max()) if np.any(f_contact) else nan
    return dynamic, static, len(kept)


def same(a: float, b: float) -> bool:
    """Bit for bit, NaN and the sign of zero included."""
    return repr(float(a)) == repr(float(b))


# --- random contact sets --------------------------------------------------------------------
GRID = st.sampled_from([-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0])  # ties: duplicates, collinear points, stacks
COORD = st.one_of(GRID, st.floats(-1, 1))
POINT = st.tuples(COORD, COORD, st.one_of(st.just(0.0), COORD))
FORCE = st.one_of(st.sampled_from([(0.0, 0.0, -1.0), (0.0, 0.0, -9.81 * 120), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0),
                                   (-0.95, 0.1, -0.3)]),
                  st.tuples(COORD, COORD, COORD).filter(lambda f: any(f)))


@settings(max_examples=1500, deadline=None)
@given(st.lists(POINT, min_size=1, max_size=14), st.tuples(COORD, COORD, st.floats(-0.5, 1.5)), FORCE,
       st.sampled_from([1e-7, 1e-3, 1.0, 1e4]), st.sampled_from([0.0, 3.0, 1e3]))
def test_margin_equals_the_old_computation(points, com, force, scale, offset):
    points = np.array(points) * scale + offset
    com, force = np.array(com) * scale + offset, np.array(force)
    expected = ref_margin(points, com, force / np.abs(force).max())
    assert same(force_angle_margin_rad(points, com, force), expected)


@settings(max_examples=1500, deadline=None)
@given(st.lists(st.tuples(COORD, COORD), min_size=1, max_size=14), st.sampled_from([0.0, 1e-9, 1e-3, 0.3]))
def test_hull_equals_the_old_hull(points, tol):
    q = np.array(points)
    assert hull_2d(q[:, 0].tolist(), q[:, 1].tolist(), tol) == ref_hull_2d(q, tol)


# --- MuJoCo states (the tumbling_box fixture of conftest.py) ------------------------------


@pytest.mark.parametrize("cone, condim", [("elliptic", 3), ("elliptic", 4), ("pyramidal", 3), ("elliptic", 1)])
def test_meter_equals_the_old_meter(tumbling_box, cone, condim):
    model, states = tumbling_box(cone, condim)
    meter = StabilityMeter(model)
    assert sum(d.ncon > 0 for d in states) > 100
    buf = np.zeros(6)
    for data in states:
        reading = meter.measure(data)
        dynamic, static, n = ref_measure(meter, data)
        assert same(reading.dynamic_rad, dynamic) and same(reading.static_rad, static) and reading.n_contacts == n
        ids = np.arange(data.ncon)
        expected = []
        for i in ids:
            mujoco.mj_contactForce(model, data, i, buf)
            expected.append(buf[:3].copy())
        assert contact_forces(model, data, ids).tobytes() == np.array(expected).reshape(-1, 3).tobytes()


def test_meter_equals_the_old_meter_on_the_stairs_climb():
    import gymnasium as gym

    import flipper_rl  # noqa: F401  (registers the envs)
    from flipper_rl.control.reference import ScriptedController

    env = gym.make("flipper_rl/FlipperStairs-v0")
    try:
        obs, _ = env.reset(seed=0)
        base, controller = env.unwrapped, ScriptedController()
        meter = StabilityMeter(base.model)
        for _ in range(60):
            obs, _, terminated, _, _ = env.step(controller.act(obs, base))
            reading = meter.measure(base.data)
            dynamic, static, n = ref_measure(meter, base.data)
            assert same(reading.dynamic_rad, dynamic) and same(reading.static_rad, static)
            assert reading.n_contacts == n
            if terminated:
                break
    finally:
        env.close()
