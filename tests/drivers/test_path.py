"""Line optimisation, its box-constrained QP, curvature and speed profiles."""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse
from scipy.optimize import lsq_linear

from demo_rl.drivers.field import DistanceField
from demo_rl.drivers.path import ReferencePath, box_qp, optimise_path, resample, signed_curvature
from demo_rl.drivers.speed import curvature_cap, speed_profile
from demo_rl.maps.model import MazeMap
from demo_rl.planning.planner import plan_path


def test_box_qp_matches_bounded_least_squares(rng: np.random.Generator) -> None:
    a = rng.normal(size=(30, 12))
    b = rng.normal(size=30)
    lo, hi = -0.2 * np.ones(12), 0.3 * np.ones(12)
    x = box_qp(sparse.csc_matrix(a.T @ a), -(a.T @ b), lo, hi)
    ref = lsq_linear(a, b, bounds=(lo, hi), tol=1e-12).x
    np.testing.assert_allclose(x, ref, atol=1e-6)


def test_resample_and_curvature_of_a_circle() -> None:
    t = np.linspace(0.0, math.pi, 200)
    circle = np.stack([5.0 * np.cos(t), 5.0 * np.sin(t)], axis=1)  # counter-clockwise: left turn
    pts = resample(circle, 0.5)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.all(np.abs(steps - 0.5) < 0.02)
    np.testing.assert_allclose(signed_curvature(pts)[1:-1], 0.2, rtol=0.01)
    np.testing.assert_allclose(signed_curvature(pts[::-1])[1:-1], -0.2, rtol=0.01)


def test_optimised_line_is_smoother_keeps_its_ends_and_the_clearance(wall_map: MazeMap) -> None:
    plan = plan_path(wall_map, 1.6)
    field = DistanceField(wall_map)
    line = optimise_path(plan.waypoints, field, 1.9)
    np.testing.assert_allclose(line[0], plan.waypoints[0])
    np.testing.assert_allclose(line[-1], plan.waypoints[-1])
    raw = resample(plan.waypoints, 1.0)
    assert np.abs(signed_curvature(line)).max() < 0.5 * np.abs(signed_curvature(raw)).max()
    assert field.distance(line).min() > 1.5


def test_speed_profile_brakes_in_time() -> None:
    s = np.arange(0.0, 50.0, 0.5)
    cap = np.where((s > 30) & (s < 35), 4.0, 20.0)
    v = speed_profile(s, cap, lambda v, i: 5.0, lambda v, i: 8.0, 0.0)
    assert v[0] == 0.0 and np.all(v <= cap + 1e-12)
    ds = np.diff(s)
    assert np.all(v[:-1] ** 2 <= v[1:] ** 2 + 2 * 8.0 * ds + 1e-9)  # never faster than it can brake
    assert np.all(v[1:] ** 2 <= v[:-1] ** 2 + 2 * 5.0 * ds + 1e-9)  # never faster than it can accelerate
    assert abs(v[s.searchsorted(20.0)] - math.sqrt(16.0 + 2 * 8.0 * 10.5)) < 1e-9  # 10.5 m before the cap


def test_curvature_cap_and_reference_queries() -> None:
    k = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    cap = curvature_cap(k, 8.0, 20.0, window=1)
    np.testing.assert_allclose(cap, [20.0, 4.0, 4.0, 4.0, 20.0, 20.0])
    path = ReferencePath.from_points(np.stack([np.arange(11.0), np.zeros(11)], axis=1), np.arange(11.0))
    assert path.length == 10.0
    assert path.closest(np.array([3.2, 1.0]), 0) == (3, math.hypot(0.2, 1.0))
    np.testing.assert_allclose(path.point_at(2.5), [2.5, 0.0])
    assert path.min_speed(2.0, 5.0) == 2.0
