import math
import time

import numpy as np
import pytest

from demo_rl.errors import PlanningError
from demo_rl.maps.model import MazeMap, Pose
from demo_rl.planning.planner import DEFAULT_MARGIN, densify, plan_between, plan_path


def test_straight_line_without_obstacles(open_map: MazeMap) -> None:
    plan = plan_path(open_map, 1.0)
    assert plan.waypoints.shape == (2, 2)
    assert plan.length == pytest.approx(50.0)


def test_detour_around_a_box_is_the_known_shortest_path(box_map: MazeMap) -> None:
    c = 1.0
    plan = plan_path(box_map, c)
    # Around the box corner at (40, 40) (or (40, 60)): tangent to the corner offset by c·(1+margin) mitred.
    r = c * (1 + DEFAULT_MARGIN)
    corner_a = np.array([40 - r, 40 - r])
    corner_b = np.array([60 + r, 40 - r])
    expected = (
        np.linalg.norm(corner_a - [10, 50]) + np.linalg.norm(corner_b - corner_a) + np.linalg.norm([90, 50] - corner_b)
    )
    # The 90° corner is approximated by two nodes on the circumscribed arc, so the path is at most this long
    # and at least the exact length around quarter circles of radius c.
    exact_round = 2 * math.sqrt(30**2 + 10**2 - c**2) + 20 + 2 * c * 0  # lower estimate
    assert exact_round - 1.0 < plan.length <= expected + 1e-6
    assert abs(plan.waypoints[1:-1, 1] - 50).min() > 10  # goes around, not through
    assert len(plan.waypoints) >= 4


def test_path_keeps_the_clearance(box_map: MazeMap) -> None:
    from demo_rl.geometry import point_polygon_distance

    c = 2.0
    plan = plan_path(box_map, c)
    pts = densify(plan.waypoints, 0.1)
    assert point_polygon_distance(pts, box_map.obstacles[0]).min() >= c - 1e-6


def test_gap_admits_only_small_clearances() -> None:
    walls = (
        np.array([[18, 0], [22, 0], [22, 13.0], [18, 13.0]], float),
        np.array([[18, 17.0], [22, 17.0], [22, 30], [18, 30]], float),
    )
    m = MazeMap("gap", (40, 30), Pose(4, 15, 0), (36, 15), walls)
    assert plan_path(m, 1.9).length == pytest.approx(32.0)
    with pytest.raises(PlanningError, match="no path"):
        plan_path(m, 2.1)


def test_concave_pocket_goal() -> None:
    u = np.array([[40, 40], [60, 40], [60, 44], [44, 44], [44, 56], [60, 56], [60, 60], [40, 60]], float)
    m = MazeMap("pocket", (100, 100), Pose(10, 50, 0), (52, 50), (u,))
    plan = plan_path(m, 1.0)
    # The path must go around the U's back wall and enter from the open side (x = 60).
    assert plan.waypoints[:, 0].max() > 60
    r = 1.0 * (1 + DEFAULT_MARGIN)
    a, b, cc = np.array([40 - r, 40 - r]), np.array([60 + r, 40 - r]), np.array([60 + r, 44 + r])
    expected = (
        np.linalg.norm(a - [10, 50]) + np.linalg.norm(b - a) + np.linalg.norm(cc - b) + np.linalg.norm([52, 50] - cc)
    )
    # Two-node arcs at the 90° corners cut inside the mitred corners: at most the mitred length.
    assert expected - 1.5 < plan.length <= expected + 1e-6


def test_unreachable_goal_raises_quickly() -> None:
    ring = []
    for x0, y0, x1, y1 in ((40, 40, 60, 42), (40, 58, 60, 60), (40, 40, 42, 60), (58, 40, 60, 60)):
        ring.append(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float))
    m = MazeMap("closed", (100, 100), Pose(10, 10, 0), (50, 50), tuple(ring))
    t = time.perf_counter()
    with pytest.raises(PlanningError, match="no path"):
        plan_path(m, 1.0)
    assert time.perf_counter() - t < 2.0


def test_start_close_to_a_wall_still_plans() -> None:
    m = MazeMap("near", (40, 20), Pose(0.8, 10, 0), (35, 10), ())
    assert plan_path(m, 1.6).length == pytest.approx(34.2)


def test_start_on_the_wall_is_an_error() -> None:
    with pytest.raises(PlanningError, match="start touches"):
        plan_between(np.array([0.0, 5.0]), np.array([10.0, 5.0]), (20, 20), [], 1.0)


def test_densify_spacing() -> None:
    wp = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 3.0]])
    cps = densify(wp, 4.0)
    assert np.allclose(cps[-1], [10, 3]) and any(np.allclose(c, [10, 0]) for c in cps)
    gaps = np.linalg.norm(np.diff(np.vstack([wp[:1], cps]), axis=0), axis=1)
    assert gaps.max() <= 4.0 + 1e-9 and len(cps) == 4


def test_planner_matches_brute_force_visibility_graph(rng: np.random.Generator) -> None:
    """A* over the lazily tested reduced graph equals Dijkstra over the full visibility graph.

    The full graph may be shorter by a hair: nodes sit 2 % beyond the clearance, so an edge that is not quite
    tangent at a node can still pass the clearance test. The reduced graph ignores those (≤ 0.01 %).
    """
    import scipy.sparse.csgraph as csg

    from demo_rl.maps.generator import generate_map
    from demo_rl.planning import kernels
    from demo_rl.planning.planner import ObstacleArrays, corner_nodes

    for seed in range(5):
        m = generate_map(seed, 0.8)
        c = 1.6
        plan = plan_path(m, c)
        arrays = ObstacleArrays.from_polygons(m.obstacles)
        nodes, _, _ = corner_nodes(m.obstacles, c)
        w, h = m.size
        ok = (nodes[:, 0] >= c) & (nodes[:, 0] <= w - c) & (nodes[:, 1] >= c) & (nodes[:, 1] <= h - c)
        nodes = nodes[ok]
        nodes = nodes[
            kernels.capped_clearances(nodes, c, arrays.edge_a, arrays.edge_b, arrays.poly_start, arrays.poly_box)
            >= c * (1 - 1e-9)
        ]
        pts = np.vstack([m.start_xy, m.goal_xy, nodes])
        n = len(pts)
        W = np.zeros((n, n))
        for i in range(n):
            for j in range(i + 1, n):
                if kernels.segment_clear(
                    pts[i, 0],
                    pts[i, 1],
                    pts[j, 0],
                    pts[j, 1],
                    c,
                    arrays.edge_a,
                    arrays.edge_b,
                    arrays.poly_start,
                    arrays.poly_box,
                ):
                    W[i, j] = W[j, i] = np.linalg.norm(pts[i] - pts[j])
        dist = csg.dijkstra(W, indices=0)[1]
        assert dist - 1e-9 <= plan.length <= dist * (1 + 1e-4)
