"""Shortest collision-free paths through a maze: visibility graph over inflated obstacles + A*.

Every obstacle is inflated by the vehicle's clearance ``c``: a corner of the obstacle becomes one node on the
mitred offset (or a few nodes on a polygon circumscribing the rounded corner when the corner is sharp), placed a
hair (``margin``) further out so that edges along the offset boundary pass the clearance test. Nodes closer than
``c`` to another obstacle or to the arena wall are dropped, which also closes gaps narrower than ``2c``. An edge
is allowed when it keeps at least ``c`` from every obstacle edge (an exact test against the obstacle grown by a
disc of radius ``c``). Start and goal may sit closer than ``c`` to a wall; their edges are then allowed down to
their own clearance. See :mod:`demo_rl.planning.kernels` for the lazy A* itself.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from demo_rl.errors import PlanningError
from demo_rl.geometry import FloatArray
from demo_rl.planning import kernels

if TYPE_CHECKING:  # planning reads maps duck-typed; maps (the generator, the checks) call the planner
    from demo_rl.maps.model import MazeMap

DEFAULT_MARGIN = 0.02
"""Relative extra distance of the graph nodes beyond the clearance."""
_MAX_ARC_STEP = math.pi / 3.0


@dataclass(frozen=True)
class Plan:
    """A planned path.

    Attributes:
        waypoints: ``(K + 1, 2)`` path corners from the start (row 0) to the goal (last row).
        length: path length (m).
        clearance: the clearance it was planned with (m).
        edge_tests: how many visibility tests the search made (a cost measure).
    """

    waypoints: FloatArray
    length: float
    clearance: float
    edge_tests: int


@dataclass(frozen=True)
class ObstacleArrays:
    """Obstacle edges packed for the kernels: edges grouped by polygon with an axis-aligned box per polygon."""

    edge_a: FloatArray
    edge_b: FloatArray
    poly_start: np.ndarray
    poly_box: FloatArray

    @staticmethod
    def from_polygons(polys: tuple[FloatArray, ...] | list[FloatArray]) -> ObstacleArrays:
        """Pack ``polys`` (each ``(k, 2)``)."""
        if len(polys) == 0:
            z = np.zeros((0, 2))
            return ObstacleArrays(z, z.copy(), np.zeros(1, dtype=np.int64), np.zeros((0, 4)))
        edge_a = np.ascontiguousarray(np.concatenate(polys, axis=0), dtype=np.float64)
        counts = np.array([len(p) for p in polys], dtype=np.int64)
        poly_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        # Each polygon's vertices rolled by one (edge k ends where edge k + 1 starts), all polygons in one gather.
        nxt = np.arange(1, len(edge_a) + 1)
        nxt[poly_start[1:] - 1] = poly_start[:-1]
        edge_b = edge_a[nxt]
        starts = poly_start[:-1]
        poly_box = np.stack(
            [
                np.minimum.reduceat(edge_a[:, 0], starts),
                np.minimum.reduceat(edge_a[:, 1], starts),
                np.maximum.reduceat(edge_a[:, 0], starts),
                np.maximum.reduceat(edge_a[:, 1], starts),
            ],
            axis=1,
        )
        return ObstacleArrays(edge_a, edge_b, poly_start, np.ascontiguousarray(poly_box))


def corner_nodes(
    polys: tuple[FloatArray, ...] | list[FloatArray], clearance: float, margin: float = DEFAULT_MARGIN
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Graph nodes around the convex corners of CCW polygons.

    A corner with exterior turn φ gets ``k = ⌈φ / 60°⌉`` nodes on the polygon circumscribing the arc of radius
    ``clearance·(1 + margin)`` around it (one mitred node for blunt corners).

    Returns:
        ``(nodes, din, dout)``: node positions and, per node, the unit directions of the inflated boundary
        arriving at and leaving the node (counter-clockwise), used for the tangency test.
    """
    if len(polys) == 0:
        z = np.zeros((0, 2))
        return z, z.copy(), z.copy()
    arrays = ObstacleArrays.from_polygons(polys)
    return kernels.corner_nodes_kernel(arrays.edge_a, arrays.poly_start, clearance, margin, _MAX_ARC_STEP)


def plan_between(
    start: FloatArray,
    goal: FloatArray,
    size: tuple[float, float],
    obstacles: tuple[FloatArray, ...] | list[FloatArray],
    clearance: float,
    *,
    margin: float = DEFAULT_MARGIN,
    packed: ObstacleArrays | None = None,
) -> Plan:
    """Shortest path from ``start`` to ``goal`` keeping ``clearance`` from obstacles and the arena wall.

    Raises:
        PlanningError: when no path exists.
    """
    if clearance <= 0:
        raise PlanningError(f"clearance must be positive, got {clearance}")
    arrays = packed or ObstacleArrays.from_polygons(obstacles)
    w, h = size
    cnodes, din, dout = corner_nodes(obstacles, clearance, margin)
    if len(cnodes):
        inside = (
            (cnodes[:, 0] >= clearance)
            & (cnodes[:, 0] <= w - clearance)
            & (cnodes[:, 1] >= clearance)
            & (cnodes[:, 1] <= h - clearance)
        )
        cnodes, din, dout = cnodes[inside], din[inside], dout[inside]
    if len(cnodes):
        clear = kernels.capped_clearances(
            np.ascontiguousarray(cnodes), clearance, arrays.edge_a, arrays.edge_b, arrays.poly_start, arrays.poly_box
        )
        keep = clear >= clearance * (1.0 - 1e-9)
        cnodes, din, dout = cnodes[keep], din[keep], dout[keep]
    ends = np.array([start, goal], dtype=np.float64)
    end_clear = kernels.capped_clearances(
        ends, clearance, arrays.edge_a, arrays.edge_b, arrays.poly_start, arrays.poly_box
    )
    wall = np.minimum.reduce([ends[:, 0], ends[:, 1], w - ends[:, 0], h - ends[:, 1]])
    end_clear = np.minimum(end_clear, wall)
    if np.any(end_clear <= 1e-9):
        label = "start" if end_clear[0] <= 1e-9 else "goal"
        raise PlanningError(f"the {label} touches an obstacle or the arena wall")
    nodes = np.ascontiguousarray(np.concatenate([ends, cnodes], axis=0))
    zeros = np.zeros((2, 2))
    din_all = np.ascontiguousarray(np.concatenate([zeros, din], axis=0))
    dout_all = np.ascontiguousarray(np.concatenate([zeros, dout], axis=0))
    is_corner = np.ones(len(nodes), dtype=np.bool_)
    is_corner[:2] = False
    node_clear = np.full(len(nodes), clearance)
    node_clear[:2] = np.minimum(clearance, end_clear * 0.999)
    parent, tests = kernels.astar(
        nodes,
        din_all,
        dout_all,
        is_corner,
        node_clear,
        0,
        1,
        arrays.edge_a,
        arrays.edge_b,
        arrays.poly_start,
        arrays.poly_box,
    )
    if parent[1] < 0 and not np.allclose(start, goal):
        raise PlanningError(
            f"no path from start ({start[0]:g}, {start[1]:g}) to goal ({goal[0]:g}, {goal[1]:g}) "
            f"with {clearance:g} m clearance"
        )
    order = [1]
    while order[-1] != 0:
        order.append(int(parent[order[-1]]))
        if len(order) > len(nodes):  # pragma: no cover - parent pointers form a tree
            raise PlanningError("internal error: cycle in planner parents")
    pts = nodes[order[::-1]]
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    return Plan(waypoints=pts, length=length, clearance=clearance, edge_tests=int(tests))


def plan_path(
    m: MazeMap,
    clearance: float,
    *,
    margin: float = DEFAULT_MARGIN,
    extra_obstacles: tuple[FloatArray, ...] = (),
) -> Plan:
    """Plan the shortest path of map ``m`` from its start to its goal with ``clearance`` (m)."""
    obstacles = tuple(m.obstacles) + tuple(extra_obstacles)
    return plan_between(m.start_xy, m.goal_xy, m.size, obstacles, clearance, margin=margin)


def densify(waypoints: FloatArray, spacing: float) -> FloatArray:
    """Checkpoints along ``waypoints`` (start excluded, goal included) at most ``spacing`` metres apart.

    Every path corner is a checkpoint; long legs get evenly spaced intermediate ones.
    """
    out: list[FloatArray] = []
    for a, b in itertools.pairwise(waypoints):
        seg = float(np.linalg.norm(b - a))
        k = max(1, math.ceil(seg / spacing - 1e-9))
        for j in range(1, k + 1):
            out.append(a + (b - a) * (j / k))
    if not out:
        return np.asarray(waypoints[-1:], dtype=np.float64).copy()
    return np.array(out)
