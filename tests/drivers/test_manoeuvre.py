"""Kinematic arcs and the manoeuvre search."""

from __future__ import annotations

import math

import numpy as np

from demo_rl.drivers.field import DistanceField
from demo_rl.drivers.manoeuvre import arc_poses, body_outline, outline_clearance, search
from demo_rl.maps.model import MazeMap, Pose
from demo_rl.vehicles import CAR


def test_arcs_follow_the_kinematic_bicycle() -> None:
    poses = arc_poses(CAR, 0.0, 0.0, 0.0, np.array([0.0, -1.0, 1.0]), np.array([2.0, 2.0, -2.0]), np.array([0.5, 1.0]))
    np.testing.assert_allclose(poses[0, -1], [2.0, 0.0, 0.0], atol=1e-12)  # straight ahead
    kappa = math.tan(CAR.max_steer) / CAR.wheelbase
    assert abs(poses[1, -1, 2] - 2.0 * kappa) < 1e-12  # full left: heading grows by κ·s
    assert abs(poses[2, -1, 2] - 2.0 * kappa) < 1e-12  # full right backwards: also turns left
    assert poses[2, -1, 0] < 0  # and moves back


def test_search_finds_a_clear_way_out_of_a_dead_end() -> None:
    # A 9 m wide corridor closed on the right; the car faces the dead end and must end up facing left.
    top = np.array([[0.0, 9.0], [30.0, 9.0], [30.0, 10.0], [0.0, 10.0]])
    m = MazeMap("corridor", (30.0, 15.0), Pose(24.0, 4.5, 0.0), (3.0, 4.5), (top,))
    field = DistanceField(m)
    outline = body_outline(CAR.length, CAR.width, 0.2)
    found = search(field, outline, CAR, (24.0, 4.5, 0.0), np.array([16.0, 4.5]), math.pi)
    assert found is not None
    assert np.any(found.direction < 0)  # it backs up at least once
    end = found.poses[-1]
    assert math.hypot(end[0] - 16.0, end[1] - 4.5) <= 1.0
    assert abs((end[2] - math.pi + math.pi) % (2 * math.pi) - math.pi) <= math.radians(25)
    assert outline_clearance(field, outline, found.poses).min() > 0.0
