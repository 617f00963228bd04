"""Helpers shared by the drivers."""

from __future__ import annotations

import math

import numpy as np

from demo_rl.drivers.base import cluster_hulls, world_velocity
from demo_rl.geometry import signed_area


def test_cluster_hulls_groups_nearby_points() -> None:
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [5.0, 5.0], [20.0, 20.0]])
    hulls = cluster_hulls(pts, link=1.5, pad=0.3)
    assert len(hulls) == 3
    assert all(signed_area(h) > 0 for h in hulls)  # counter-clockwise
    areas = sorted(round(signed_area(h), 6) for h in hulls)
    assert areas == [0.36, 0.36, round(1.6 * 0.6, 6)]
    assert cluster_hulls(np.zeros((0, 2)), 1.0, 0.3) == []


def test_world_velocity_undoes_the_body_frame() -> None:
    h = math.radians(30)
    state = {"heading": h, "v_forward": 2.0, "v_lateral": 0.0}
    np.testing.assert_allclose(world_velocity(state), [2 * math.cos(h), 2 * math.sin(h)])
