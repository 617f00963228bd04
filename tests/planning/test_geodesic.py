"""The geodesic distance field: decreasing along the planned path, 0 at the goal, never below the straight line in
free space, continuous where a vehicle can be, deterministic."""

import numpy as np
import pytest

from demo_rl.errors import PlanningError
from demo_rl.maps.builtin import resolve_map
from demo_rl.maps.generator import generate_map
from demo_rl.maps.model import MazeMap, Pose
from demo_rl.planning.geodesic import GeodesicField, cell_clearances, geodesic_field
from demo_rl.planning.planner import ObstacleArrays, densify, plan_path
from demo_rl.vehicles import spec_for


def _maps(vehicle: str) -> list[MazeMap]:
    return [resolve_map(n) for n in "ABCDE"] + [generate_map(s, 1.0, vehicle) for s in range(3)]


def _clearances(m: MazeMap, f: GeodesicField) -> np.ndarray:
    a = ObstacleArrays.from_polygons(list(m.obstacles))
    nx, ny = f.values.shape
    return cell_clearances(nx, ny, f.cell, *map(float, m.size), 5.0, a.edge_a, a.edge_b, a.poly_start, a.poly_box)


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_the_field_falls_along_the_planned_path_to_zero_at_the_goal(vehicle: str) -> None:
    spec = spec_for(vehicle)
    # (Not on every map: where a gap up to 0.7 m narrower than the planner's opens a shorter way, the field follows
    # that, and along the planned path it can rise, e.g. by 0.16 m on the drone's random map of seed 5.)
    for m in _maps(vehicle):
        f = GeodesicField.for_map(m, spec.planning_clearance)
        plan = plan_path(m, spec.planning_clearance)
        pts = np.concatenate([plan.waypoints[:1], densify(plan.waypoints, 1.0)])
        d = f.distances(pts)
        assert np.all(np.diff(d) < 0), m.name  # every metre along the route brings the goal closer
        assert d[-1] == pytest.approx(f.distance(*m.goal_xy))  # the route ends at the goal...
        assert d[-1] <= f.cell  # ... where the field is ~0 (the interpolation of its cell)
        # The route's own length from each of its points is what the field estimates (fast marching: a bit more).
        along = plan.length - np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        assert np.all(d >= np.hypot(*(pts - m.goal_xy).T) - 1e-9), m.name
        if m.name in "ABCDE":
            assert d[0] == pytest.approx(along[0], rel=0.06), m.name


def test_the_field_is_never_below_the_straight_line_in_free_space_and_continuous_where_a_vehicle_fits() -> None:
    spec = spec_for("car")
    for m in [resolve_map(n) for n in "ABCDE"]:
        f = GeodesicField.for_map(m, spec.planning_clearance)
        clear = _clearances(m, f)
        nx, ny = f.values.shape
        cx, cy = (np.arange(nx) + 0.5) * f.cell, (np.arange(ny) + 0.5) * f.cell
        straight = np.hypot(cx[:, None] - m.goal_xy[0], cy[None, :] - m.goal_xy[1])
        free = clear >= spec.planning_clearance
        assert np.all(f.values[free] >= straight[free] - 1e-9), m.name
        # Off the grid's cells too: random points whose interpolation stencil is free.
        rng = np.random.default_rng(0)
        pts = rng.uniform([0, 0], m.size, size=(2000, 2))
        i = np.clip(np.floor(pts / f.cell - 0.5).astype(int), 0, [nx - 2, ny - 2])
        ok = free[i[:, 0], i[:, 1]] & free[i[:, 0] + 1, i[:, 1]] & free[i[:, 0], i[:, 1] + 1]
        ok &= free[i[:, 0] + 1, i[:, 1] + 1]
        assert np.all(f.distances(pts[ok]) >= np.hypot(*(pts[ok] - m.goal_xy).T) - 1e-9)
        # Where the car's centre can be (half its width from a wall), neighbouring cells differ by little: touching
        # a wall does not make the potential jump.
        fits = clear >= spec.min_clearance
        jumps = [
            np.abs(np.diff(f.values, axis=0))[fits[1:] & fits[:-1]],
            np.abs(np.diff(f.values, axis=1))[fits[:, 1:] & fits[:, :-1]],
        ]
        assert max(float(j.max()) for j in jumps) <= 4.0 * f.cell, m.name


def test_the_same_map_gives_the_same_field_and_bad_inputs_are_refused() -> None:
    m = generate_map(11, 1.0, "car")
    a, b = GeodesicField.for_map(m, 1.6), GeodesicField.for_map(m, 1.6)
    assert np.array_equal(a.values, b.values)
    assert np.all(np.isfinite(a.values)) and a.values.shape == (160, 160)
    wall = MazeMap("wall", (30.0, 20.0), Pose(5.0, 10.0, 0.0), (30.0, 10.0), ())
    with pytest.raises(PlanningError, match="touches"):
        GeodesicField.for_map(wall, 1.0)
    with pytest.raises(PlanningError, match="positive"):
        geodesic_field((30.0, 20.0), (), np.array([20.0, 10.0]), 0.0)


def test_a_goal_closer_to_a_wall_than_the_clearance_is_still_reached() -> None:
    """As in the planner, the goal's own clearance applies around it: the field is not cut off from it."""
    near = MazeMap("near", (40.0, 20.0), Pose(5.0, 10.0, 0.0), (38.8, 10.0), ())
    f = GeodesicField.for_map(near, 1.6)
    assert f.distance(5.0, 10.0) == pytest.approx(33.8, abs=0.5)
    assert f.distance(38.8, 10.0) <= f.cell
