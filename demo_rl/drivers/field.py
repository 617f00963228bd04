"""Exact signed distances to a maze's walls and obstacles, for the heuristic drivers' clearance queries.

One compiled kernel answers "how far is this point from the nearest wall or obstacle edge" for many points at
once: positive in free space, negative inside an obstacle or outside the arena, in metres. Obstacles whose
bounding box is further than the best distance found so far are skipped, so a query costs about the number of
obstacles nearby. Obstacles the driver discovers on the way (lidar hits the map does not explain) are kept as
points (folded into :meth:`DistanceField.distance` by brute force: there are few) and as convex hulls around
groups of them (:meth:`DistanceField.set_hulls`).
"""

from __future__ import annotations

import math

import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.maps.model import MazeMap
from demo_rl.planning.kernels import signed_distances
from demo_rl.planning.planner import ObstacleArrays


class DistanceField:
    """Signed distance (m) to the nearest wall or obstacle of a map, plus obstacle points found later.

    Args:
        maze_map: the map (arena border and obstacles).
    """

    def __init__(self, maze_map: MazeMap) -> None:
        self.size = (float(maze_map.size[0]), float(maze_map.size[1]))
        self._arrays = ObstacleArrays.from_polygons(list(maze_map.obstacles))
        self._points = np.zeros((0, 2))
        self._point_keys: set[tuple[int, int]] = set()
        self._hulls: ObstacleArrays | None = None

    # ------------------------------------------------------------------------------------------ discovered
    @property
    def extra_points(self) -> FloatArray:
        """Obstacle points added with :meth:`add_points` (``(n, 2)``)."""
        return self._points

    def add_points(self, points: FloatArray, spacing: float = 0.25) -> int:
        """Remember obstacle points (one per ``spacing`` grid cell); returns how many were new."""
        new = []
        for p in np.asarray(points, dtype=np.float64).reshape(-1, 2):
            key = (math.floor(p[0] / spacing), math.floor(p[1] / spacing))
            if key not in self._point_keys:
                self._point_keys.add(key)
                new.append(p)
        if new:
            self._points = np.concatenate([self._points, np.array(new)], axis=0)
        return len(new)

    def set_hulls(self, polygons: list[FloatArray]) -> None:
        """Polygons (CCW) around groups of discovered points, counted as obstacles by :meth:`distance`."""
        self._hulls = ObstacleArrays.from_polygons(polygons) if polygons else None

    # --------------------------------------------------------------------------------------------- queries
    def static_distance(self, points: FloatArray) -> FloatArray:
        """Signed distance (m) of ``points`` (``(n, 2)``) to the map's walls and obstacles only."""
        p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        a = self._arrays
        return np.asarray(
            signed_distances(p, self.size[0], self.size[1], a.edge_a, a.edge_b, a.poly_start, a.poly_box, True)
        )

    def distance(self, points: FloatArray) -> FloatArray:
        """Signed distance (m) of ``points`` to the nearest wall, obstacle, discovered point or hull."""
        d = self.static_distance(points)
        p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        if self._hulls is not None:
            h = self._hulls
            d = np.minimum(d, signed_distances(p, 0.0, 0.0, h.edge_a, h.edge_b, h.poly_start, h.poly_box, False))
        if len(self._points):
            diff = p[:, None, :] - self._points[None, :, :]
            d = np.minimum(d, np.sqrt(np.min(np.sum(diff * diff, axis=2), axis=1)))
        return d
