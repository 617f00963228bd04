"""The distance field against the straightforward polygon distance."""

from __future__ import annotations

import numpy as np

from demo_rl.drivers.field import DistanceField
from demo_rl.geometry import point_polygon_distance, points_in_polygon
from demo_rl.maps.model import MazeMap


def _reference(m: MazeMap, p: np.ndarray) -> np.ndarray:
    w, h = m.size
    d = np.minimum.reduce([p[:, 0], p[:, 1], w - p[:, 0], h - p[:, 1]])
    for poly in m.obstacles:
        dist = point_polygon_distance(p, poly)
        inside = points_in_polygon(p, poly)
        d = np.where(inside, np.minimum(d, -dist), np.where(d > 0, np.minimum(d, dist), d))
    return d


def test_signed_distance_matches_the_polygon_distance(wall_map: MazeMap, rng: np.random.Generator) -> None:
    field = DistanceField(wall_map)
    p = rng.uniform([-2.0, -2.0], [42.0, 32.0], size=(500, 2))
    np.testing.assert_allclose(field.distance(p), _reference(wall_map, p), atol=1e-9)
    assert field.distance(np.array([[20.0, 10.0]]))[0] == -2.0  # inside the wall, 2 m from its sides
    assert field.distance(np.array([[-1.0, 10.0]]))[0] < 0  # outside the arena


def test_discovered_points_and_hulls_count_as_obstacles(wall_map: MazeMap) -> None:
    field = DistanceField(wall_map)
    q = np.array([[30.0, 15.0]])
    before = field.distance(q)[0]
    assert field.add_points(np.array([[31.0, 15.0], [31.05, 15.05]]), spacing=0.5) == 1  # same cell: kept once
    assert field.distance(q)[0] == 1.0
    assert field.static_distance(q)[0] == before  # the map alone is unchanged
    field.set_hulls([np.array([[29.0, 14.0], [29.5, 14.0], [29.5, 16.0], [29.0, 16.0]])])
    assert abs(field.distance(q)[0] - 0.5) < 1e-9  # the hull is nearer than the point
    assert field.distance(np.array([[29.2, 15.0]]))[0] < 0
