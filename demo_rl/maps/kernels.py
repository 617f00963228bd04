"""Compiled (numba) kernels of the random map generator: the tests a candidate obstacle must pass.

Each kernel repeats, operation for operation, the numpy arithmetic of the functions of :mod:`demo_rl.geometry`
that the generator used before (:func:`~demo_rl.geometry.clean_polygon`, the vertex distances,
:func:`~demo_rl.geometry.points_in_polygon`, :func:`~demo_rl.geometry.point_polygon_distance`,
:func:`~demo_rl.geometry.find_self_intersection`): the same IEEE operations in the same order (numba, like
numpy's element-wise loops, fuses no multiply-add), so they decide the same way, bit for bit. The one exception is
the fold test of two adjacent edges, where numpy takes vector norms and a dot product through BLAS (whose
summation order is its own): there :func:`candidate_status` answers only when the decision is clear by a wide
margin and otherwise says "undecided", and the caller decides with the numpy functions
(``tests/maps/test_generator.py`` compares both over many random polygons, ``tests/maps/test_map_digest.py`` the
maps).
"""

from __future__ import annotations

import math

import numba
import numpy as np

ACCEPT = 1
"""The candidate passes every test."""
REJECT = 0
"""The candidate fails a test."""
UNDECIDED = 2
"""A fold test too close to call here: decide with :func:`demo_rl.geometry.find_self_intersection`."""

_EPS = 1e-12
_BAND = 1e-6
"""Relative margin by which a BLAS-rounded quantity must clear its threshold for the kernel to decide."""


@numba.njit(cache=True, nogil=True)
def clean_polygon_kernel(poly: np.ndarray, tol: float) -> np.ndarray:
    """:func:`demo_rl.geometry.clean_polygon` of a C-contiguous float64 ``(k, 2)`` array."""
    n = poly.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    m = 0
    for i in range(n):
        j = (i - 1) % n
        dx = poly[i, 0] - poly[j, 0]
        dy = poly[i, 1] - poly[j, 1]
        if math.sqrt(dx * dx + dy * dy) > tol:
            keep[i] = True
            m += 1
    p = np.empty((m, 2))
    k = 0
    for i in range(n):
        if keep[i]:
            p[k, 0], p[k, 1] = poly[i, 0], poly[i, 1]
            k += 1
    changed = True
    while changed and p.shape[0] >= 3:
        changed = False
        n = p.shape[0]
        big = 0.0
        for i in range(n):
            big = max(big, abs(p[i, 0]), abs(p[i, 1]))
        limit = tol * (1.0 + big)
        flat = np.zeros(n, dtype=np.bool_)
        n_flat = 0
        for i in range(n):
            a, c = (i - 1) % n, (i + 1) % n
            cross = (p[i, 0] - p[a, 0]) * (p[c, 1] - p[i, 1]) - (p[i, 1] - p[a, 1]) * (p[c, 0] - p[i, 0])
            if abs(cross) <= limit:
                flat[i] = True
                n_flat += 1
        if n_flat:
            left = n - n_flat if n - n_flat >= 3 else 0
            q = np.empty((left, 2))
            k = 0
            if left:
                for i in range(n):
                    if not flat[i]:
                        q[k, 0], q[k, 1] = p[i, 0], p[i, 1]
                        k += 1
            p = q
            changed = True
    return p


@numba.njit(cache=True, nogil=True)
def _inside_or_near(poly: np.ndarray, px: float, py: float, r: float) -> bool:
    """``points_in_polygon(p, poly)[0] or point_polygon_distance(p, poly)[0] < r`` (the generator's ``_near``)."""
    n = poly.shape[0]
    crossings = 0
    best = np.inf
    for i in range(n):
        x1, y1 = poly[i, 0], poly[i, 1]
        j = (i + 1) % n
        x2, y2 = poly[j, 0], poly[j, 1]
        if (y1 > py) != (y2 > py):
            xint = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
            if px < xint:
                crossings += 1
        abx, aby = x2 - x1, y2 - y1
        apx, apy = px - x1, py - y1
        t = (apx * abx + apy * aby) / max(abx * abx + aby * aby, _EPS)
        t = min(max(t, 0.0), 1.0)
        dx = px - (x1 + t * abx)
        dy = py - (y1 + t * aby)
        d = math.sqrt(dx * dx + dy * dy)
        if d < best:
            best = d
    return crossings % 2 == 1 or best < r


@numba.njit(cache=True, nogil=True)
def _min_vertex_distance(poly: np.ndarray, px: float, py: float) -> float:
    best = np.inf
    for i in range(poly.shape[0]):
        dx, dy = poly[i, 0] - px, poly[i, 1] - py
        best = min(best, math.sqrt(dx * dx + dy * dy))
    return best


@numba.njit(cache=True, nogil=True)
def _fold(ox: float, oy: float, qx: float, qy: float, sx: float, sy: float) -> int:
    """The fold test ``_adjacent_overlap(o, q, shared=s)``: 1 fold, 0 none, -1 too close to call."""
    ux, uy = ox - sx, oy - sy
    vx, vy = qx - sx, qy - sy
    cross = ux * vy - uy * vx
    limit = 1e-12 * (math.sqrt(ux * ux + uy * uy) * math.sqrt(vx * vx + vy * vy) + _EPS)
    if abs(cross) > limit * (1.0 + _BAND):
        return 0
    if abs(cross) >= limit * (1.0 - _BAND):
        return -1
    dot = ux * vx + uy * vy
    if abs(dot) <= _BAND * (abs(ux * vx) + abs(uy * vy)):
        return -1
    return 1 if dot > 0.0 else 0


@numba.njit(cache=True, nogil=True)
def _cross_or_touch(a0: float, a1: float, b0: float, b1: float, c0: float, c1: float, d0: float, d1: float) -> bool:
    """``geometry._segments_intersect_many`` of segment ab with the one segment cd."""
    o1 = (d0 - c0) * (a1 - c1) - (d1 - c1) * (a0 - c0)
    o2 = (d0 - c0) * (b1 - c1) - (d1 - c1) * (b0 - c0)
    o3 = (b0 - a0) * (c1 - a1) - (b1 - a1) * (c0 - a0)
    o4 = (b0 - a0) * (d1 - a1) - (b1 - a1) * (d0 - a0)
    if ((o1 > 0 and o2 < 0) or (o1 < 0 and o2 > 0)) and ((o3 > 0 and o4 < 0) or (o3 < 0 and o4 > 0)):
        return True
    lo0, hi0 = min(c0, d0) - 1e-12, max(c0, d0) + 1e-12
    lo1, hi1 = min(c1, d1) - 1e-12, max(c1, d1) + 1e-12
    plo0, phi0 = min(a0, b0) - 1e-12, max(a0, b0) + 1e-12
    plo1, phi1 = min(a1, b1) - 1e-12, max(a1, b1) + 1e-12
    if abs(o1) <= _EPS and lo0 <= a0 <= hi0 and lo1 <= a1 <= hi1:
        return True
    if abs(o2) <= _EPS and lo0 <= b0 <= hi0 and lo1 <= b1 <= hi1:
        return True
    if abs(o3) <= _EPS and plo0 <= c0 <= phi0 and plo1 <= c1 <= phi1:
        return True
    return abs(o4) <= _EPS and plo0 <= d0 <= phi0 and plo1 <= d1 <= phi1


@numba.njit(cache=True, nogil=True)
def self_intersects(p: np.ndarray) -> int:
    """Whether :func:`demo_rl.geometry.find_self_intersection` finds a pair: 1 yes, 0 no, -1 too close to call."""
    n = p.shape[0]
    undecided = False
    for i in range(n):
        a0, a1 = p[i, 0], p[i, 1]
        b0, b1 = p[(i + 1) % n, 0], p[(i + 1) % n, 1]
        if i + 1 < n:
            f = _fold(a0, a1, p[(i + 2) % n, 0], p[(i + 2) % n, 1], b0, b1)
            if f == 1:
                return 1
            undecided = undecided or f == -1
        lo0, hi0 = min(a0, b0) - 1e-9, max(a0, b0) + 1e-9
        lo1, hi1 = min(a1, b1) - 1e-9, max(a1, b1) + 1e-9
        stop = n - 1 if i == 0 else n
        for j in range(i + 2, stop):
            c0, c1 = p[j, 0], p[j, 1]
            d0, d1 = p[(j + 1) % n, 0], p[(j + 1) % n, 1]
            if min(c0, d0) - 1e-9 > hi0 or max(c0, d0) + 1e-9 < lo0:
                continue
            if min(c1, d1) - 1e-9 > hi1 or max(c1, d1) + 1e-9 < lo1:
                continue
            if _cross_or_touch(a0, a1, b0, b1, c0, c1, d0, d1):
                return 1
        if i == 0 and n - 1 > 1:
            f = _fold(b0, b1, p[n - 1, 0], p[n - 1, 1], a0, a1)
            if f == 1:
                return 1
            undecided = undecided or f == -1
    return -1 if undecided else 0


@numba.njit(cache=True, nogil=True)
def candidate_status(
    poly: np.ndarray, sx: float, sy: float, gx: float, gy: float, clear_radius: float, vertex_test: bool
) -> int:
    """The generator's tests of a cleaned candidate obstacle with at least 3 vertices, but its area: simple
    (no self-intersection), and no vertex (with ``vertex_test``) nor any point within ``clear_radius`` of the
    start and of the goal. :data:`ACCEPT`, :data:`REJECT` or :data:`UNDECIDED`."""
    near_vertex = min(_min_vertex_distance(poly, sx, sy), _min_vertex_distance(poly, gx, gy)) < clear_radius
    if vertex_test and near_vertex:
        return REJECT
    if _inside_or_near(poly, sx, sy, clear_radius) or _inside_or_near(poly, gx, gy, clear_radius):
        return REJECT
    s = self_intersects(poly)
    if s == 1:
        return REJECT
    return UNDECIDED if s == -1 else ACCEPT
