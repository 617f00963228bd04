"""The distance to a map's goal through free space, on a grid: the geodesic progress potential of the envs.

:func:`geodesic_field` computes, once per map, the length of the shortest route from every point of the arena to
the goal that keeps the planner's clearance from obstacles and the arena wall (obstacles inflated as in
:mod:`demo_rl.planning.planner`), and :class:`GeodesicField` reads it at any point by bilinear interpolation.

* **Free cells.** The arena is cut into square cells of :data:`GEODESIC_CELL` metres. A cell is free when its
  centre is outside every obstacle and keeps at least the clearance less :data:`CONNECT_SLACK` cells (0.35 m) from
  every obstacle edge and the border: the least slack with which every gap the planner passes (twice the
  clearance wide) stays open on the grid at any angle. A gap up to 0.7 m narrower than the planner's may then be
  open too (on 5 of 40 random car maps at difficulty 1.0 the field's route from the start was 6–25 % shorter than
  the planned path for that reason; the car still fits through such a gap with 0.35 m to spare on each side).
  Near a goal that sits closer than that to a wall, cells down to the goal's own clearance are free too (the
  planner allows the goal's edges the same).
* **Distances.** A first-order fast-marching method (Sethian 1996) solves the eikonal equation ``|∇T| = 1`` over
  the free cells, from the cells within :data:`SEED_CELLS` cells of the goal, which start at their exact
  straight-line distance. Unlike an 8-neighbour Dijkstra (up to 8 % too long at 22.5° to the grid at any
  distance) its relative error shrinks with the distance; fast marching overestimates, so in free space the field
  is never below the straight-line distance. At the start it is above the planner's path length by 0–1.6 % on
  the built-in maps for the car (0.7–5.2 % for the drone) and by 2.1 % (median) on random car maps at difficulty
  1.0.
* **The rest.** A cell in the clearance band along a wall or an obstacle takes the value of the nearest reached
  cell on its side of the wall (Euclidean distance transform), so a vehicle that touches a wall sees no jump: its
  potential is that of the free space next to it (and may be below the straight-line distance there, by at most
  the clearance and a cell). Pockets that only a gap narrower than the field's clearance leads into, and such
  gaps, are marched on from the cells at their mouths; where such a gap joins two routes of different length the
  field jumps inside it (a vehicle that squeezes through, touching both sides, gains or loses the difference).
  Cells inside obstacles, and places enclosed by them, take the nearest value.

The marching order is fixed (ties by cell index), so the same map gives the same field bit for bit.
"""

from __future__ import annotations

import heapq
import math
from typing import TYPE_CHECKING

import numba
import numpy as np

from demo_rl.errors import PlanningError
from demo_rl.geometry import FloatArray
from demo_rl.planning import kernels
from demo_rl.planning.kernels import signed_distances
from demo_rl.planning.planner import ObstacleArrays

if TYPE_CHECKING:  # planning reads maps duck-typed
    from demo_rl.maps.model import MazeMap

GEODESIC_CELL = 0.5
"""Grid cell size (m) of the geodesic field: 160 × 160 cells on an 80 × 80 m random map."""
CONNECT_SLACK = 0.5**0.5
"""Cells count as free down to the clearance less this many cell sizes: the least margin with which every gap the
planner passes (2 × clearance wide) holds a 4-connected chain of free cell centres at any angle (h·√2 wide)."""
SQRT2 = 2.0**0.5
SEED_CELLS = 2.0
"""Cells whose centre is within this many cell sizes of the goal start at their straight-line distance."""


def cell_clearances(
    nx: int,
    ny: int,
    cell: float,
    width: float,
    height: float,
    cap: float,
    edge_a: np.ndarray,
    edge_b: np.ndarray,
    poly_start: np.ndarray,
    poly_box: np.ndarray,
) -> np.ndarray:
    """Signed clearance of every cell centre, capped at ``cap``: the distance to the nearest obstacle edge or
    border wall, negative inside an obstacle; ``(nx, ny)`` (:func:`~demo_rl.planning.kernels.signed_distances`)."""
    xs, ys = (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
    centres = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    d = signed_distances(centres, width, height, edge_a, edge_b, poly_start, poly_box, True, cap)
    return d.reshape(nx, ny)


@numba.njit(cache=True, nogil=True)
def fast_march(
    step: np.ndarray, seed_i: np.ndarray, seed_j: np.ndarray, seed_d: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """First-order fast marching of ``|∇T| = step / cell`` from the seeds (cell indices and their start values):
    ``step[i, j]`` is the cost (m) of crossing cell ``(i, j)``, ``inf`` where it is blocked. Unreached cells stay
    ``inf``."""
    nx, ny = step.shape
    t = np.full((nx, ny), np.inf)
    known = np.zeros((nx, ny), dtype=np.bool_)
    heap = [(seed_d[0], seed_i[0] * ny + seed_j[0])]
    t[seed_i[0], seed_j[0]] = seed_d[0]
    for k in range(1, seed_i.shape[0]):
        i, j = seed_i[k], seed_j[k]
        if seed_d[k] < t[i, j]:
            t[i, j] = seed_d[k]
            heapq.heappush(heap, (seed_d[k], i * ny + j))
    di = (-1, 1, 0, 0)
    dj = (0, 0, -1, 1)
    while len(heap) > 0:
        d, idx = heapq.heappop(heap)
        i, j = idx // ny, idx % ny
        if known[i, j] or d > t[i, j]:
            continue
        known[i, j] = True
        for k in range(4):
            u, v = i + di[k], j + dj[k]
            if u < 0 or u >= nx or v < 0 or v >= ny or known[u, v] or not step[u, v] < np.inf:
                continue
            hc = step[u, v]
            a = np.inf
            if u > 0 and known[u - 1, v]:
                a = t[u - 1, v]
            if u < nx - 1 and known[u + 1, v]:
                a = min(a, t[u + 1, v])
            b = np.inf
            if v > 0 and known[u, v - 1]:
                b = t[u, v - 1]
            if v < ny - 1 and known[u, v + 1]:
                b = min(b, t[u, v + 1])
            if a > b:
                a, b = b, a
            # one-sided update when the other axis has no known neighbour (b = inf) or is too far behind
            new = a + hc if b - a >= hc else 0.5 * (a + b + math.sqrt(2.0 * hc * hc - (a - b) * (a - b)))
            if new < t[u, v]:
                t[u, v] = new
                heapq.heappush(heap, (new, u * ny + v))
    return t


class GeodesicField:
    """Distances (m) to the goal through free space on a grid of cell centres, read by bilinear interpolation.

    Args:
        values: ``(nx, ny)`` distances at the cell centres ``((i + ½)·cell, (j + ½)·cell)``, all finite.
        cell: the cell size (m).
    """

    def __init__(self, values: FloatArray, cell: float) -> None:
        if values.ndim != 2 or min(values.shape) < 2 or not np.all(np.isfinite(values)):
            raise PlanningError("a geodesic field needs at least 2 × 2 finite values")
        self.values = values
        self.cell = float(cell)
        self._rows: list[list[float]] = values.tolist()
        self._inv = 1.0 / self.cell
        self._imax, self._jmax = values.shape[0] - 2, values.shape[1] - 2

    @staticmethod
    def for_map(m: MazeMap, clearance: float, *, cell: float = GEODESIC_CELL) -> GeodesicField:
        """The field of map ``m``'s goal with ``clearance`` (m; the vehicle's planning clearance)."""
        return geodesic_field(m.size, tuple(m.obstacles), m.goal_xy, clearance, cell=cell)

    def distance(self, x: float, y: float) -> float:
        """Metres to the goal from ``(x, y)`` (points off the grid read its edge)."""
        fx, fy = x * self._inv - 0.5, y * self._inv - 0.5
        i = min(max(math.floor(fx), 0), self._imax)
        j = min(max(math.floor(fy), 0), self._jmax)
        tx = min(max(fx - i, 0.0), 1.0)
        ty = min(max(fy - j, 0.0), 1.0)
        r0, r1 = self._rows[i], self._rows[i + 1]
        return (1.0 - tx) * ((1.0 - ty) * r0[j] + ty * r0[j + 1]) + tx * ((1.0 - ty) * r1[j] + ty * r1[j + 1])

    def distances(self, points: FloatArray) -> FloatArray:
        """:meth:`distance` of each row of ``points`` (``(n, 2)``)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return np.array([self.distance(float(x), float(y)) for x, y in p])


def geodesic_field(
    size: tuple[float, float],
    obstacles: tuple[FloatArray, ...] | list[FloatArray],
    goal: FloatArray,
    clearance: float,
    *,
    cell: float = GEODESIC_CELL,
) -> GeodesicField:
    """The :class:`GeodesicField` of ``goal`` in an arena of ``size`` with ``obstacles`` (module docstring).

    Raises:
        PlanningError: a clearance or cell size that is not positive, a goal that touches an obstacle or the arena
            wall, or no free cell near the goal.
    """
    from scipy.ndimage import distance_transform_edt

    if not (clearance > 0 and cell > 0):
        raise PlanningError(f"clearance and cell size must be positive, got {clearance} and {cell}")
    w, h = float(size[0]), float(size[1])
    nx, ny = max(2, math.ceil(w / cell)), max(2, math.ceil(h / cell))
    arrays = ObstacleArrays.from_polygons(list(obstacles))
    clear = cell_clearances(
        nx, ny, cell, w, h, clearance, arrays.edge_a, arrays.edge_b, arrays.poly_start, arrays.poly_box
    )
    gx, gy = float(goal[0]), float(goal[1])
    cx = (np.arange(nx) + 0.5) * cell
    cy = (np.arange(ny) + 0.5) * cell
    to_goal = np.hypot(cx[:, None] - gx, cy[None, :] - gy)
    open_at = clearance - CONNECT_SLACK * cell
    free = clear >= open_at
    ends = np.array([[gx, gy]])
    goal_clear = min(
        float(
            kernels.capped_clearances(
                ends, clearance, arrays.edge_a, arrays.edge_b, arrays.poly_start, arrays.poly_box
            )[0]
        ),
        gx,
        gy,
        w - gx,
        h - gy,
    )
    if goal_clear <= 0.0:
        raise PlanningError(f"the goal ({gx:g}, {gy:g}) touches an obstacle or the arena wall")
    if goal_clear < open_at:  # a goal near a wall: free down to its own clearance around it, as the planner does
        free |= (to_goal <= clearance + SEED_CELLS * cell) & (clear >= goal_clear * 0.999)
    seeds = free & (to_goal <= SEED_CELLS * cell)
    if not seeds.any():
        raise PlanningError(f"no free cell near the goal ({gx:g}, {gy:g})")
    si, sj = np.nonzero(seeds)
    step = np.where(free, float(cell), np.inf)
    t = fast_march(step, si.astype(np.int64), sj.astype(np.int64), to_goal[si, sj])
    reached = np.isfinite(t)
    if not reached.all():
        # The clearance band along walls and obstacles: the value of the nearest reached cell, when that cell is
        # about as far as the band is deep there (so on the cell's own side of the wall).
        dist, (ii, jj) = distance_transform_edt(~reached, return_indices=True)
        band = ~reached & (clear > 0.0) & (dist * cell <= open_at - clear + SQRT2 * cell)
        t = np.where(band, t[ii, jj], t)
        # Pockets behind gaps narrower than the field's clearance, and those gaps: marched on from the cells next to
        # them, so that their distances continue those of the way in.
        rest = ~np.isfinite(t) & (clear > 0.0)
        edge = np.zeros_like(rest)
        edge[1:] |= rest[:-1]
        edge[:-1] |= rest[1:]
        edge[:, 1:] |= rest[:, :-1]
        edge[:, :-1] |= rest[:, 1:]
        ei, ej = np.nonzero(edge & np.isfinite(t))
        if len(ei):
            t2 = fast_march(np.where(rest, float(cell), np.inf), ei.astype(np.int64), ej.astype(np.int64), t[ei, ej])
            t = np.where(rest, t2, t)
        unset = ~np.isfinite(t)  # inside obstacles, or enclosed by them: the nearest value
        if unset.any():
            ii, jj = distance_transform_edt(unset, return_distances=False, return_indices=True)
            t = t[ii, jj]
    return GeodesicField(t, cell)


__all__ = ["GEODESIC_CELL", "GeodesicField", "geodesic_field"]
