"""The force-angle margin of Papadopoulos and Rey (ICRA 1996) on a support by contact points: pure numpy.

:mod:`flipper_rl.sim.stability` explains the measure and reads a MuJoCo model's contacts for it; this module
is the geometry: the support's hull seen along the force (:mod:`flipper_rl.sim.hull`) and the signed angle
of each tip-over axis. Angles are in radians.
"""

from __future__ import annotations

import math

import numpy as np

from flipper_rl.sim.hull import apart, corner_stacks, hull_sorted
from flipper_rl.validation import show

_REL_TOL = 1e-9
"""Relative to the support's size: projected points nearer than this are one point, and a hull
corner nearer than this to the line through its neighbours is no corner (collinear)."""


_SIN_TOL = 1e-12
"""A sine of the force angle below this (relative) is rounding: the force's line meets the axis."""


def _check_array(name: str, value, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (None: any length on that axis)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
    if arr is None or arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape,
                                                                                              strict=True)):
        raise ValueError(f"{name}={show(value)} is not an array of shape {want}; allowed: finite numbers, "
                         f"shape {want}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={show(value)} has a non-finite entry; allowed: finite numbers, shape {want}")
    return arr


def force_angle_margin_rad(points_w, com_w, force_w) -> float:
    """The force-angle stability margin (rad) of a support by contact points.

    The support polygon is the convex hull of ``points_w``, its corners ordered by the 2-D hull
    of their projection onto the plane orthogonal to ``force_w``. For each tip-over axis (hull
    edge ``p_i -> p_{i+1}``, unit ``a_i``) the angle between the force and the line from the
    centre of mass to the axis, both orthogonal to ``a_i``, is taken positive when the force's
    line through the centre of mass passes inside the polygon on that edge's side.

    Degenerate supports: on a segment (2 points, or collinear ones) both directions of the
    segment are axes, so the margin is at most 0; on one point it is minus the angle between
    the force and the line from the centre of mass to the point; on none (airborne) it is NaN.
    An axis through the centre of mass itself (no lever) counts 0. Where points are stacked
    along the force (one projection), every axis through any of them is a tip-over axis.

    Args:
        points_w: (n, 3) world positions of the contacts with the ground (m); n may be 0.
        com_w: (3,) world position of the centre of mass (m).
        force_w: (3,) net force through the centre of mass other than the support reactions
            (N); at rest ``m * g``, pointing down. Only its direction matters.

    Returns:
        The smallest angle over the tip-over axes (rad), in [-pi, pi]; NaN without points.

    Raises:
        ValueError: If an argument has the wrong shape or a non-finite entry, or the force is 0.
    """
    if np.size(points_w) == 0 and np.ndim(points_w) <= 2:
        points = np.zeros((0, 3))  # [] or np.empty((0, 3)): airborne, still check the rest
    else:
        points = _check_array("points_w", points_w, (None, 3))
    com = _check_array("com_w", com_w, (3,))
    force = _check_array("force_w", force_w, (3,))
    peak = np.abs(force).max()
    if peak == 0:
        raise ValueError(f"force_w={show(force_w)} is zero; allowed: a non-zero finite force")
    if len(points) == 0:
        return float("nan")
    return _margin(points, com, force / peak)  # scaled: squaring a force of 1e-200 N would underflow


def _margin(points: np.ndarray, com: np.ndarray, force) -> float:
    """:func:`force_angle_margin_rad` on checked arrays, at least one point and a force of order 1
    (three floats or an array)."""
    rows = (points - com).tolist()
    return _margin_on(rows, _support_tol(rows, com.tolist()), force)


def _support_tol(rows: list[list[float]], com: list[float]) -> float:
    """The tolerance the support's extent sets: ``rows`` are its points relative to the centre of mass
    ``com``; what the static and the dynamic margin of one state share."""
    # The support's extent, but no less than rounding in ``points - com`` can fake: a support at
    # the centre of mass would otherwise be sized (and shaped) by that noise alone. (max and -min
    # of plain floats: the largest |x| without numpy reductions.)
    size = max(max(map(max, rows)), -min(map(min, rows)), 1e-5 * max(max(com), -min(com))) or np.finfo(float).tiny
    return _REL_TOL * size


def _margin_on(rows: list[list[float]], tol: float, force) -> float:
    """:func:`_margin` on a support: its points relative to the centre of mass and :func:`_support_tol`.

    The work is on plain floats: a support has a handful of edges, and each numpy call on arrays that
    small costs more (a few us) than the arithmetic itself. The projection stays a matmul: its rounding
    (BLAS's, fused multiply-adds where the CPU has them) is the margin's.
    """
    fx, fy, fz = force.tolist() if isinstance(force, np.ndarray) else force
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    fx, fy, fz = fx / norm, fy / norm, fz / norm
    # (u, v, up) right-handed with up = -f: a counter-clockwise hull in (u, v) runs
    # counter-clockwise seen from "above", i.e. against the force, which fixes the sign below.
    # u = helper x up / |.|, helper the x axis (or y where up is near x); v = up x u.
    if abs(fx) < 0.9:
        ux, uy, uz = 0.0, fz, -fy
    else:
        ux, uy, uz = -fz, 0.0, fx
    n_u = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / n_u, uy / n_u, uz / n_u
    vx, vy, vz = -fy * uz + fz * uy, -fz * ux + fx * uz, -fx * uy + fy * ux
    if fx == fy == 0.0 and fz == -1.0:
        # Gravity along -z (the static margin): u = -y, v = x, so the matmul's products are by 0 and
        # +-1, exact; its q is (-y, x) but for the sign of a zero, which no test of the hull sees.
        qx, qy = [-r[1] for r in rows], [r[0] for r in rows]
    else:
        qx, qy = (np.array(rows) @ np.array([[ux, vx], [uy, vy], [uz, vz]])).T.tolist()
    pts = sorted(zip(qx, qy, range(len(qx)), strict=True))
    hull = hull_sorted(pts, tol)
    on_com = tol * tol  # a lever this short is none: its direction would be noise

    if len(hull) == 1:
        # Every point lies on the force's line through one spot: the worst of them decides.
        worst = 0.0
        for px, py, pz in rows:
            if px * px + py * py + pz * pz <= on_com:
                continue  # the point is the centre of mass: the force's line meets it, angle 0
            cx, cy, cz = fy * pz - fz * py, fz * px - fx * pz, fx * py - fy * px
            worst = max(worst, math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), fx * px + fy * py + fz * pz))
        return -worst

    # Points stacked along the force project onto one corner, and which of them a tip-over axis
    # runs through is then undecided (a sort's tie-break would pick one, differently once the
    # whole is turned): each is tried and the worst axis counts.
    stacks = [[rows[c]] for c in hull] if apart(pts, tol) else corner_stacks(qx, qy, rows, hull, tol)
    m = len(hull)
    # a segment's two "edges" run both ways: p0->p1, p1->p0
    return _worst_axis_rad([(p, n) for k in range(m) for p in stacks[k] for n in stacks[(k + 1) % m]],
                           fx, fy, fz, on_com)


def _worst_axis_rad(axes: list[tuple[list[float], list[float]]], fx: float, fy: float, fz: float,
                    on_com: float) -> float:
    """The smallest signed force angle about the axes p -> n (both relative to the centre of mass),
    unit force f; inf without an axis. One loop for all of them rather than a Python call per axis."""
    best = math.inf
    for (px, py, pz), n in axes:
        ax, ay, az = n[0] - px, n[1] - py, n[2] - pz
        n_a = math.sqrt(ax * ax + ay * ay + az * az)
        if n_a == 0:
            continue  # one point in both neighbouring stacks: no axis
        ax, ay, az = ax / n_a, ay / n_a, az / n_a
        d = px * ax + py * ay + pz * az  # lever l: com -> axis, orthogonal to the axis
        lx, ly, lz = px - d * ax, py - d * ay, pz - d * az
        if lx * lx + ly * ly + lz * lz <= on_com:
            best = min(best, 0.0)  # an axis through the centre of mass: no lever, the angle is 0
            continue
        e = fx * ax + fy * ay + fz * az  # g: the force orthogonal to the axis
        gx, gy, gz = fx - e * ax, fy - e * ay, fz - e * az
        # g and l are orthogonal to the axis, so g x l lies along it: its component is
        # |g||l| sin(theta), negative (P&R's sigma) when the line passes inside. atan2 keeps
        # the precision that arccos loses near 0.
        sin = -((gy * lz - gz * ly) * ax + (gz * lx - gx * lz) * ay + (gx * ly - gy * lx) * az)
        if abs(sin) <= _SIN_TOL * math.sqrt((gx * gx + gy * gy + gz * gz) * (lx * lx + ly * ly + lz * lz)):
            # The force's line meets the axis, to rounding: the angle is 0, or pi for a force pointing
            # away from the axis (no moment about it), not +-pi by the sign of a rounding error.
            sin = 0.0
        best = min(best, math.atan2(sin, gx * lx + gy * ly + gz * lz))
    return best
