"""The 2-D convex hull of a support polygon's projected contact points, for :mod:`flipper_rl.sim.stability`.

Written out rather than scipy.spatial.ConvexHull (Qhull): a support has a handful of points, Qhull
refuses collinear and coincident ones (a segment, a single point: the supports that matter most
here), and its call costs more than this whole loop on so few points.
"""

from __future__ import annotations

import math


def _chain(pts: list[tuple[float, float, int]]) -> list[tuple[float, float, int]]:
    """One half of the monotone chain over sorted ``pts``, its last point left off (the other half's first)."""
    out: list[tuple[float, float, int]] = []
    n = 0  # len(out), kept by hand: these loops run a few hundred times per step
    for p in pts:
        x, y, _ = p
        while n >= 2:
            (ox, oy, _), (ax, ay, _) = out[n - 2], out[n - 1]
            # Exact test (no tolerance): with x nearly tied a tolerance here could drop a far
            # point for a near-duplicate; the tolerances come after, on the convex polygon.
            if (ax - ox) * (y - oy) - (ay - oy) * (x - ox) > 0:
                break
            out.pop()
            n -= 1
        out.append(p)
        n += 1
    out.pop()
    return out


def hull_2d(qx: list[float], qy: list[float], tol: float) -> list[int]:
    """Indices of the convex hull of the 2-D points ``(qx[i], qy[i])``, counter-clockwise (Andrew's
    monotone chain).

    Corners within ``tol`` of another corner, or of the line through their two neighbours, are
    dropped: nearly collinear points give a segment's two ends, a cluster one point.
    """
    # Plain floats (the caller's lists): indexing numpy scalars one by one costs ~10 x more in these loops.
    return hull_sorted(sorted(zip(qx, qy, range(len(qx)), strict=True)), tol)


def hull_sorted(pts: list[tuple[float, float, int]], tol: float) -> list[int]:
    """:func:`hull_2d` of the points ``(x, y, index)`` sorted (by x, then y, then index)."""
    corners: list[tuple[float, float, int]] = []
    lx = ly = math.nan  # the last corner kept; NaN: none yet (every test against it fails)
    for p in _chain(pts) + _chain(pts[::-1]):
        # near-duplicates of a convex polygon are neighbours
        if not (abs(p[0] - lx) <= tol and abs(p[1] - ly) <= tol):
            corners.append(p)
            lx, ly = p[0], p[1]
    m = len(corners)
    while m > 1 and abs(corners[-1][0] - corners[0][0]) <= tol and abs(corners[-1][1] - corners[0][1]) <= tol:
        corners.pop()
        m -= 1
    if m <= 1:
        return [pts[0][2]]
    removed = True
    while removed and m > 2:  # again until none goes: a removal changes the neighbours
        removed, k = False, 0
        while m > 2 and k < m:
            (px, py, _), (vx, vy, _), (nx, ny, _) = corners[k - 1], corners[k], corners[(k + 1) % m]
            ex, ey = nx - px, ny - py
            base = math.hypot(ex, ey)
            # A corner that juts out of the line through its neighbours by at most tol, and lies
            # between them: of collinear points only the middle ones go, never an end (in a sliver
            # all three corners are near the others' line). A spike between near-duplicate
            # neighbours stays: their line has no direction.
            if (base > tol and (vx - px) * ey - (vy - py) * ex <= tol * base
                    and 0 < (vx - px) * ex + (vy - py) * ey < base * base):
                corners.pop(k)
                m -= 1
                removed, k = True, max(k - 1, 0)  # the corner before has a new neighbour
            else:
                k += 1
    return [c[2] for c in corners]


def apart(pts: list[tuple[float, float, int]], tol: float) -> bool:
    """Whether every two of the sorted points ``(x, y, index)`` differ by more than ``tol`` in x or in y:
    then every corner's stack in :func:`corner_stacks` is the corner alone.

    One pass in x order: the points within ``tol`` of one another in x are neighbours in that order,
    so each is compared with the few before it that are that close in x (mostly none).
    """
    for j in range(1, len(pts)):
        x, y, _ = pts[j]
        i = j - 1
        while i >= 0 and x - pts[i][0] <= tol:
            if abs(y - pts[i][1]) <= tol:
                return False
            i -= 1
    return True


def corner_stacks(qx: list[float], qy: list[float], rows: list[list[float]], hull: list[int],
                  tol: float) -> list[list[list[float]]]:
    """The points at each corner of ``hull``: ``rows[i]`` of every point within ``tol`` of the corner
    in both coordinates, one per spot (points within ``tol`` of one another in every coordinate of
    ``rows`` are one).

    Points stacked along the force project onto one corner; which of them a tip-over axis runs
    through is then undecided, so the caller tries each. Mostly a corner is one point: its stack
    is ``[rows[corner]]``.
    """
    stacks = []
    for c in hull:
        cx, cy = qx[c], qy[c]
        near = [i for i, x in enumerate(qx) if abs(x - cx) <= tol and abs(qy[i] - cy) <= tol]
        if len(near) == 1:  # the corner itself
            stacks.append([rows[c]])
            continue
        stack: list[list[float]] = []
        for i in near:
            if all(max(abs(a - b) for a, b in zip(rows[i], s, strict=True)) > tol for s in stack):
                stack.append(rows[i])
        stacks.append(stack)
    return stacks
