"""Convex free-space cells along a route: rectangles that cover it piece by piece, grown until they meet a wall.

The route (the minimum-curvature line around the shortest path, which keeps more than the cells' clearance) is cut
greedily into pieces whose bounding box, in the frame of the piece's chord, is free: every sample of it keeps
``clearance`` from the walls (the distance field of the heuristic drivers). Each box then grows its four sides in
turn, a strip of :data:`GROW_STEP` at a time, while the new strip stays free. Consecutive pieces share an end
point, so a trajectory can pass from one cell to the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demo_rl.drivers.field import DistanceField
from demo_rl.geometry import FloatArray

GROW_STEP = 0.25
"""Metres a side grows per try."""
MAX_GROW = 20.0
"""Largest growth of a side (m)."""


@dataclass(frozen=True)
class Cell:
    """A rectangle ``{p : lo ≤ R·(p − origin) ≤ hi}`` with ``R``'s rows the segment tangent and normal.

    Attributes:
        origin: the segment start (m).
        axes: ``(2, 2)`` rows: unit tangent, unit normal.
        lo: lower extents (m) along the tangent and the normal.
        hi: upper extents (m).
    """

    origin: FloatArray
    axes: FloatArray
    lo: FloatArray
    hi: FloatArray

    def halfplanes(self) -> tuple[FloatArray, FloatArray]:
        """``(A, b)`` with the cell as ``A p ≤ b`` (four rows)."""
        a = np.concatenate([self.axes, -self.axes], axis=0)
        o = self.axes @ self.origin
        b = np.concatenate([self.hi + o, -(self.lo + o)])
        return a, b

    def contains(self, p: FloatArray, tol: float = 1e-6) -> bool:
        """True if ``p`` lies in the cell."""
        a, b = self.halfplanes()
        return bool(np.all(a @ p <= b + tol))


def _strip_free(
    field: DistanceField,
    origin: FloatArray,
    axes: FloatArray,
    a_range: tuple[float, float],
    n_range: tuple[float, float],
    clearance: float,
) -> bool:
    ta = np.arange(a_range[0], a_range[1] + 1e-9, GROW_STEP)
    tn = np.arange(n_range[0], n_range[1] + 1e-9, GROW_STEP)
    if len(ta) == 0:
        ta = np.array([a_range[0]])
    if len(tn) == 0:
        tn = np.array([n_range[0]])
    ga, gn = np.meshgrid(ta, tn, indexing="ij")
    pts = origin + ga.reshape(-1, 1) * axes[0] + gn.reshape(-1, 1) * axes[1]
    return bool(np.min(field.distance(pts)) >= clearance)


def _frame(a: FloatArray, b: FloatArray) -> FloatArray:
    d = b - a
    t = d / max(float(np.hypot(*d)), 1e-9)
    return np.array([t, [-t[1], t[0]]])


def _box(points: FloatArray, origin: FloatArray, axes: FloatArray) -> tuple[FloatArray, FloatArray]:
    local = (points - origin) @ axes.T
    return local.min(axis=0), local.max(axis=0)


def grow_cell(field: DistanceField, points: FloatArray, clearance: float) -> Cell:
    """The rectangle around ``points`` (in the frame of their chord), grown (see the module docstring)."""
    a = points[0]
    axes = _frame(a, points[-1])
    lo, hi = _box(points, a, axes)
    open_sides = [True, True, True, True]  # -tangent, +tangent, -normal, +normal
    grown = 0.0
    while any(open_sides) and grown < MAX_GROW:
        grown += GROW_STEP
        for side in range(4):
            if not open_sides[side]:
                continue
            axis, sign = side // 2, 1 if side % 2 else -1
            nlo, nhi = lo.copy(), hi.copy()
            if sign > 0:
                nhi[axis] += GROW_STEP
                band = (hi[axis], nhi[axis])
            else:
                nlo[axis] -= GROW_STEP
                band = (nlo[axis], lo[axis])
            ranges = [(nlo[0], nhi[0]), (nlo[1], nhi[1])]
            ranges[axis] = band
            if _strip_free(field, a, axes, ranges[0], ranges[1], clearance):
                lo, hi = nlo, nhi
            else:
                open_sides[side] = False
    return Cell(a.copy(), axes, lo, hi)


def route_cells(
    field: DistanceField, points: FloatArray, clearance: float, max_points: int = 30
) -> tuple[list[Cell], np.ndarray]:
    """Cells covering the route ``points`` (about 1 m apart) and, per point, the index of its cell.

    A piece grows point by point while its box stays free and it has at most ``max_points`` points; a piece
    whose first two points' box is already blocked (the route itself closer than ``clearance``) is kept as is.
    """
    cells: list[Cell] = []
    owner = np.zeros(len(points), dtype=np.int64)
    i = 0
    while i < len(points) - 1:
        j = i + 1
        while j + 1 < len(points) and j + 1 - i < max_points:
            axes = _frame(points[i], points[j + 1])
            lo, hi = _box(points[i : j + 2], points[i], axes)
            if not _strip_free(field, points[i], axes, (lo[0], hi[0]), (lo[1], hi[1]), clearance):
                break
            j += 1
        cells.append(grow_cell(field, points[i : j + 1], clearance))
        owner[i:j] = len(cells) - 1
        i = j
    owner[-1] = len(cells) - 1
    return cells, owner
