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


def test_rejoin_route_heads_back_to_the_observed_checkpoints() -> None:
    from demo_rl.drivers import DroneDriverConfig, make_driver
    from demo_rl.envs.drone import DroneMazeEnv

    env = DroneMazeEnv(map="C")
    env.reset(seed=0)
    cps = np.asarray(env.checkpoints)
    assert env.next_checkpoint_index == 0
    plain = make_driver("heuristic", "drone", env)
    rejoin = make_driver("heuristic", "drone", env, config=DroneDriverConfig(rejoin_route=True))
    plain.reset(env)
    rejoin.reset(env)
    # Off the route beside the third checkpoint: it heads for a checkpoint of the window (the next four), the one
    # with the least distance from here plus route length from there, and then follows the rest.
    pos = cps[2] + np.array([0.0, 2.0])
    target, tail = rejoin.rejoin_point(pos)
    j = int(np.argmin(np.hypot(*(cps - target).T)))
    assert j in (2, 3) and np.array_equal(target, cps[j]) and np.array_equal(tail, cps[j + 1 :])
    legs = np.hypot(*np.diff(cps, axis=0).T)
    cost = [math.dist(pos, cps[k]) + float(legs[k:].sum()) for k in range(4)]
    assert j == int(np.argmin(cost))
    assert rejoin.replan(pos) and plain.replan(pos)
    assert rejoin.path is not None and plain.path is not None
    # The rejoining route runs through the remaining checkpoints; both end at the goal.
    near = [float(np.min(np.hypot(*(rejoin.path.points - c).T))) for c in cps[j + 1 :]]
    assert max(near) < 3.0  # the env's checkpoint radius
    assert np.allclose(rejoin.path.points[-1], cps[-1]) and np.allclose(plain.path.points[-1], cps[-1])
