"""The turnaround bound: chords, forced legs, 1-D minimum times, and that it binds where a route doubles back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from demo_rl.maps.builtin import builtin_map
from demo_rl.maps.model import MazeMap, Pose
from demo_rl.planning.lower_bound import STEP_ALLOWANCE, bound_breakdown
from demo_rl.planning.turnaround import (
    car_accel_limit,
    chain_legs,
    drone_envelope_time,
    drone_from_rest,
    drone_rest_to_rest,
    find_chords,
    forced_legs,
)
from demo_rl.vehicles import CAR, DRONE


def hairpin() -> MazeMap:
    """One wall from the bottom up to y = 25 between start and goal: the route doubles back around its tip."""
    wall = np.array([[19.0, 0.0], [21.0, 0.0], [21.0, 25.0], [19.0, 25.0]])
    return MazeMap("hairpin", (40.0, 40.0), Pose(10.0, 4.0, math.pi / 2), (30.0, 4.0), (wall,))


def test_forced_legs_merge_moves_in_one_direction_and_stop_at_turnarounds() -> None:
    assert forced_legs(0.0, [(5.0, math.inf), (-math.inf, 1.0)], (-1.0, 1.0)) == [5.0, 4.0]
    assert forced_legs(0.0, [(2.0, math.inf), (5.0, math.inf)], (6.0, 8.0)) == [6.0]  # one leg, no turnaround
    assert forced_legs(3.0, [(2.0, 4.0)], (2.5, 3.5)) == []  # never forced to move


def test_the_hairpin_wall_is_a_chord_with_its_tip_plus_the_clearance() -> None:
    chords = [c for c in find_chords(hairpin(), 0.5) if c.axis == 0]
    assert chords and all(c.lo == pytest.approx(25.5) and c.hi == math.inf for c in chords)
    ((up, down),) = chain_legs(hairpin(), 0.5)
    assert up == pytest.approx(25.5 - 4.0) and down == pytest.approx(25.5 - (4.0 + 2.5))


def test_drone_one_dimensional_times_match_a_fine_simulation() -> None:
    a, k, dt = DRONE.max_accel, DRONE.drag, 1e-4
    t1 = 2.0  # thrust for 2 s, then reverse until at rest
    x = v = t = 0.0
    while t < t1:
        v += (a - k * v) * dt
        x += v * dt
        t += dt
    while v > 0:
        v += (-a - k * v) * dt
        x += v * dt
        t += dt
    assert drone_rest_to_rest(x, a, k) == pytest.approx(t, abs=1e-3)
    assert drone_from_rest(x, a, k) < drone_rest_to_rest(x, a, k)
    # the envelope from the top speed at full acceleration is a constant speed
    assert drone_envelope_time(36.0, a, k, a / k) == pytest.approx(2.0, rel=1e-9)


def test_the_car_can_turn_harder_than_its_brakes_alone() -> None:
    assert car_accel_limit(CAR) > CAR.brake_force / CAR.mass + CAR.grip * 9.81


def test_the_turnaround_bound_binds_for_the_drone_where_routes_double_back() -> None:
    for name in ("A", "B"):
        b = bound_breakdown(builtin_map(name), "drone")
        assert b.turnaround_s > b.path_s
        assert b.bound_s == pytest.approx(b.turnaround_s - STEP_ALLOWANCE)
    b = bound_breakdown(hairpin(), "drone")
    assert b.turnaround_contact_free_s > 1.3 * b.path_s  # without contact; a crash can turn the drone sooner
    assert b.turnaround_s <= b.turnaround_contact_free_s


def test_the_car_bound_is_its_path_bound() -> None:
    """A crash turns the car round at no cost in its dynamics: its turnaround bound never beats the path bound."""
    for name in "ABCDE":
        b = bound_breakdown(builtin_map(name), "car")
        assert b.turnaround_s <= b.path_s
        assert b.turnaround_contact_free_s >= b.turnaround_s
