"""Reference paths for the heuristic drivers: resampling, a minimum-curvature line, and closest-point queries.

The planner's path hugs obstacle corners at the planning clearance and turns sharply there, which no car can
follow at speed. :func:`optimise_path` turns it into a smooth line the way racing-line tools do: every point of
the resampled path may slide along its normal within the free corridor (found in a :class:`DistanceField`,
keeping ``clearance`` from walls), and the offsets minimise the summed squared second differences (curvature)
plus a little length, a bound-constrained linear least-squares problem. A few re-linearised rounds give a line
that uses the room the maze offers to open up the turns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

from demo_rl.drivers.field import DistanceField
from demo_rl.geometry import FloatArray


def resample(points: FloatArray, spacing: float) -> FloatArray:
    """Points evenly spaced (about ``spacing`` m) along the polyline ``points``, ends kept."""
    pts = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    pts = pts[keep]
    if len(pts) < 2:
        return pts.copy()
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    n = max(2, math.ceil(s[-1] / spacing) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])], axis=1)


def signed_curvature(points: FloatArray) -> FloatArray:
    """Signed curvature (1/m, left turns positive) at each point, from the circle through its neighbours."""
    p = np.asarray(points, dtype=np.float64)
    k = np.zeros(len(p))
    if len(p) < 3:
        return k
    a, b, c = p[:-2], p[1:-1], p[2:]
    ab, bc, ac = b - a, c - b, c - a
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    den = np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ac, axis=1)
    k[1:-1] = np.where(den > 1e-12, 2.0 * cross / np.maximum(den, 1e-12), 0.0)
    k[0], k[-1] = k[1], k[-2]
    return k


def _normals(points: FloatArray) -> FloatArray:
    d = np.gradient(points, axis=0)
    t = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def corridor(
    points: FloatArray, normals: FloatArray, field: DistanceField, clearance: float, reach: float, step: float = 0.1
) -> tuple[FloatArray, FloatArray]:
    """How far (m) each point may move along ``-normal`` and ``+normal`` keeping ``clearance``.

    The free interval is the one containing the point itself (the march stops at the first blocked sample), so a
    point never jumps over an obstacle; a point already closer than ``clearance`` may not get any closer.
    """
    ts = np.arange(step, reach + 1e-9, step)
    need = np.minimum(clearance, field.distance(points) - 1e-3)[:, None]
    bounds = []
    for sign in (1.0, -1.0):
        q = points[:, None, :] + sign * ts[None, :, None] * normals[:, None, :]
        ok = field.distance(q.reshape(-1, 2)).reshape(len(points), len(ts)) >= need
        blocked = ~ok
        first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), len(ts))
        room = np.where(first > 0, ts[np.maximum(first - 1, 0)], 0.0)
        bounds.append(room)
    return -bounds[1], bounds[0]


def optimise_path(
    waypoints: FloatArray,
    field: DistanceField,
    clearance: float,
    *,
    spacing: float = 1.0,
    reach: float = 4.0,
    rounds: int = 6,
    length_weight: float = 0.02,
    soft_radius: float = 0.0,
    fixed_start: int = 1,
) -> FloatArray:
    """A smooth minimum-curvature line through the free corridor around the polyline ``waypoints``.

    Args:
        waypoints: ``(K, 2)`` path corners (start first, goal last); both ends stay fixed.
        field: the clearance field.
        clearance: least distance (m) from walls the line keeps (where the original path allows it).
        spacing: point spacing (m) of the optimised line.
        reach: how far (m) a point may move sideways in one round.
        rounds: re-linearisation rounds.
        length_weight: weight of the squared first differences (path length) against the curvature term.
        soft_radius: turns tighter than this radius (m) get a heavier curvature weight in the next round
            (iteratively re-weighted least squares), which evens the curvature out towards its maximum
            instead of only its mean square; 0 turns this off.
        fixed_start: how many points at the start stay where they are (e.g. to start along a heading).

    Returns:
        ``(N, 2)`` points about ``spacing`` apart.
    """
    pts = resample(waypoints, spacing)
    if len(pts) < 5:
        return pts
    for _ in range(rounds):
        n = _normals(pts)
        lo, hi = corridor(pts, n, field, clearance, reach)
        for arr in (lo, hi):
            arr[:fixed_start] = 0.0
            arr[-1] = 0.0
        weights = np.ones(len(pts) - 2)
        if soft_radius > 0.0:
            weights += (np.abs(signed_curvature(pts)[1:-1]) * soft_radius) ** 2
        e = _solve_offsets(pts, n, lo, hi, length_weight, weights)
        pts = resample(pts + e[:, None] * n, spacing)
    return pts


def _solve_offsets(
    pts: FloatArray, n: FloatArray, lo: FloatArray, hi: FloatArray, length_weight: float, weights: FloatArray
) -> FloatArray:
    """Offsets ``e`` (within ``[lo, hi]``) minimising ``Σ wᵢ|D2 (p + e n)|ᵢ² + λ |D1 (p + e n)|²``."""
    m = len(pts)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    rhs: list[np.ndarray] = []
    row0 = 0
    for coef, weight in (((1.0, -2.0, 1.0), np.sqrt(weights)), ((-1.0, 1.0), math.sqrt(length_weight))):
        count = m - len(coef) + 1
        for axis in (0, 1):
            r = row0 + np.arange(count)
            base = np.zeros(count)
            for j, c in enumerate(coef):
                idx = np.arange(count) + j
                rows.append(r)
                cols.append(idx)
                vals.append(weight * c * n[idx, axis])
                base += weight * c * pts[idx, axis]
            rhs.append(base)
            row0 += count
    a = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(row0, m))
    h = (a.T @ a).tocsc()
    q = a.T @ np.concatenate(rhs)
    return box_qp(h, q, lo, hi)


def box_qp(h: sparse.csc_matrix, q: FloatArray, lo: FloatArray, hi: FloatArray, max_iter: int = 60) -> FloatArray:
    """Minimise ``x·Hx/2 + q·x`` subject to ``lo <= x <= hi`` (primal-dual active set; ``H`` sparse SPD).

    Each iteration fixes the variables the projected Newton step would push past a bound and solves the
    rest exactly; it stops when the sets repeat. The result is clipped to the box.
    """
    m = len(q)
    diag = np.maximum(h.diagonal(), 1e-12)
    x = np.clip(np.zeros(m), lo, hi)
    grad = h @ x + q
    prev: tuple[bytes, bytes] | None = None
    for _ in range(max_iter):
        step = x - grad / diag
        at_lo = step < lo
        at_hi = (step > hi) & ~at_lo
        key = (at_lo.tobytes(), at_hi.tobytes())
        if key == prev:
            break
        prev = key
        free = ~(at_lo | at_hi)
        x = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
        if free.any():
            fixed = ~free
            rhs = -q[free] - h[free][:, fixed] @ x[fixed]
            x[free] = spsolve(h[free][:, free].tocsc(), rhs)
        grad = h @ x + q
    return np.clip(x, lo, hi)


@dataclass(frozen=True)
class ReferencePath:
    """A densely sampled path with arc length, tangents, curvature and a speed profile.

    Attributes:
        points: ``(N, 2)`` positions (m).
        s: ``(N,)`` arc length from the first point (m).
        tangents: ``(N, 2)`` unit tangents.
        curvature: ``(N,)`` signed curvature (1/m, left positive).
        speed: ``(N,)`` planned speed (m/s).
    """

    points: FloatArray
    s: FloatArray
    tangents: FloatArray
    curvature: FloatArray
    speed: FloatArray

    @staticmethod
    def from_points(points: FloatArray, speed: FloatArray | None = None) -> ReferencePath:
        """Build from positions (``speed`` zero unless given)."""
        p = np.asarray(points, dtype=np.float64)
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        d = np.gradient(p, axis=0) if len(p) > 1 else np.array([[1.0, 0.0]])
        t = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
        return ReferencePath(p, s, t, signed_curvature(p), np.zeros(len(p)) if speed is None else speed)

    def with_speed(self, speed: FloatArray) -> ReferencePath:
        """A copy with another speed profile."""
        return ReferencePath(self.points, self.s, self.tangents, self.curvature, np.asarray(speed, dtype=np.float64))

    @property
    def length(self) -> float:
        """Total length (m)."""
        return float(self.s[-1])

    def closest(self, p: FloatArray, hint: int, back: float = 5.0, ahead: float = 25.0) -> tuple[int, float]:
        """The index of the path point nearest to ``p`` within ``[s[hint] - back, s[hint] + ahead]``.

        Returns:
            ``(index, distance)``.
        """
        s0 = self.s[hint]
        lo = int(np.searchsorted(self.s, s0 - back, side="left"))
        hi = int(np.searchsorted(self.s, s0 + ahead, side="right"))
        seg = self.points[lo : max(hi, lo + 1)]
        d2 = np.sum((seg - p) ** 2, axis=1)
        j = int(np.argmin(d2))
        return lo + j, float(math.sqrt(d2[j]))

    def index_at(self, s: float) -> int:
        """The index of the first point at or beyond arc length ``s`` (clamped)."""
        return min(len(self.s) - 1, int(np.searchsorted(self.s, s, side="left")))

    def point_at(self, s: float) -> FloatArray:
        """The position at arc length ``s`` (linear interpolation, clamped)."""
        return np.array([np.interp(s, self.s, self.points[:, 0]), np.interp(s, self.s, self.points[:, 1])])

    def min_speed(self, s0: float, s1: float) -> float:
        """The least planned speed over ``[s0, s1]``."""
        i, j = self.index_at(s0), self.index_at(s1)
        return float(np.min(self.speed[i : j + 1]))
