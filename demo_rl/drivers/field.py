"""A signed distance field of a maze on a grid, for the heuristic drivers' clearance queries.

The arena walls and the map's obstacles are rasterised (PIL) onto a square grid and turned into a signed
Euclidean distance (scipy's exact EDT): positive in free space, negative inside obstacles, in metres. Queries
interpolate bilinearly. The error against the exact polygon distance is below one cell (0.1 m by default).
Obstacles the driver discovers later (lidar hits the map does not explain) are kept as points and folded into
the queries by brute force (there are few).
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage

from demo_rl.geometry import FloatArray
from demo_rl.maps.model import MazeMap

DEFAULT_RESOLUTION = 0.1
"""Grid cell size (m)."""
MAX_CELLS_PER_SIDE = 1600
"""The cell size grows for big maps so that no side has more cells than this."""
PAD_CELLS = 3
"""Occupied cells around the arena (the walls)."""


class DistanceField:
    """Signed distance (m) to the nearest wall or obstacle, sampled on a grid.

    Args:
        maze_map: the map whose arena border and obstacles are rasterised.
        resolution: cell size (m); grown for big maps (see :data:`MAX_CELLS_PER_SIDE`).
        extra_obstacles: more polygons to rasterise (e.g. obstacles found on the way).
    """

    def __init__(
        self, maze_map: MazeMap, resolution: float = DEFAULT_RESOLUTION, extra_obstacles: tuple[FloatArray, ...] = ()
    ) -> None:
        w, h = maze_map.size
        res = max(resolution, max(w, h) / MAX_CELLS_PER_SIDE)
        nx = math.ceil(w / res) + 2 * PAD_CELLS
        ny = math.ceil(h / res) + 2 * PAD_CELLS
        img = Image.new("L", (nx, ny), 0)
        draw = ImageDraw.Draw(img)
        for poly in (*maze_map.obstacles, *extra_obstacles):
            draw.polygon([(x / res + PAD_CELLS - 0.5, y / res + PAD_CELLS - 0.5) for x, y in poly], fill=1)
        occupied = np.asarray(img, dtype=bool).copy()
        # Cells whose centre lies outside the arena are wall.
        xs = (np.arange(nx) - PAD_CELLS + 0.5) * res
        ys = (np.arange(ny) - PAD_CELLS + 0.5) * res
        occupied[:, (xs <= 0.0) | (xs >= w)] = True
        occupied[(ys <= 0.0) | (ys >= h), :] = True
        outside = ndimage.distance_transform_edt(~occupied)
        inside = ndimage.distance_transform_edt(occupied)
        self.values: FloatArray = np.where(occupied, -(inside - 0.5), outside - 0.5) * res
        self.resolution = res
        self.size = (float(w), float(h))
        self._origin = -PAD_CELLS * res + 0.5 * res  # coordinate of cell centre 0
        self._points = np.zeros((0, 2))
        self._point_keys: set[tuple[int, int]] = set()

    # ------------------------------------------------------------------------------------------ discovered
    @property
    def extra_points(self) -> FloatArray:
        """Obstacle points added with :meth:`add_points` (``(n, 2)``)."""
        return self._points

    def add_points(self, points: FloatArray, spacing: float = 0.25) -> int:
        """Remember obstacle points (deduplicated on a ``spacing`` grid); returns how many were new."""
        new = []
        for p in np.asarray(points, dtype=np.float64).reshape(-1, 2):
            key = (int(math.floor(p[0] / spacing)), int(math.floor(p[1] / spacing)))
            if key not in self._point_keys:
                self._point_keys.add(key)
                new.append(p)
        if new:
            self._points = np.concatenate([self._points, np.array(new)], axis=0)
        return len(new)

    # --------------------------------------------------------------------------------------------- queries
    def static_distance(self, points: FloatArray) -> FloatArray:
        """Signed distance (m) of ``points`` (``(n, 2)``) to the map's walls and obstacles only."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        g = (p - self._origin) / self.resolution
        ny, nx = self.values.shape
        gx = np.clip(g[:, 0], 0.0, nx - 1.000001)
        gy = np.clip(g[:, 1], 0.0, ny - 1.000001)
        ix, iy = gx.astype(np.int64), gy.astype(np.int64)
        fx, fy = gx - ix, gy - iy
        v = self.values
        top = v[iy, ix] * (1 - fx) + v[iy, ix + 1] * fx
        bottom = v[iy + 1, ix] * (1 - fx) + v[iy + 1, ix + 1] * fx
        d = top * (1 - fy) + bottom * fy
        # Beyond the grid: treat as wall.
        out = (g[:, 0] < 0) | (g[:, 1] < 0) | (g[:, 0] > nx - 1) | (g[:, 1] > ny - 1)
        return np.where(out, -1.0, d)

    def distance(self, points: FloatArray) -> FloatArray:
        """Signed distance (m) of ``points`` to the nearest wall, obstacle or discovered obstacle point."""
        d = self.static_distance(points)
        if len(self._points):
            p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
            diff = p[:, None, :] - self._points[None, :, :]
            d = np.minimum(d, np.sqrt(np.min(np.sum(diff * diff, axis=2), axis=1)))
        return d
