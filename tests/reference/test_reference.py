"""Reference trajectories: exact on a straight corridor, near the fine-grid optimum on a hairpin, never below the
bound, a failed solve falls back cleanly, and cached references are reused."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from demo_rl.maps.model import MazeMap, Pose
from demo_rl.planning.lower_bound import STEP_ALLOWANCE, lower_bound_s, straight_line_time
from demo_rl.reference import build
from demo_rl.reference.build import ReferenceConfig, build_reference, reference_for
from demo_rl.reference.cache import cache_path
from demo_rl.reference.car_ocp import CarOcpConfig
from demo_rl.reference.drone_ocp import DroneOcpConfig
from demo_rl.vehicles import spec_for
from tests.planning.test_turnaround import hairpin


def corridor() -> MazeMap:
    """A 120 × 20 m corridor, start on the left facing +x, goal 110 m away."""
    return MazeMap("corridor", (120.0, 20.0), Pose(5.0, 10.0, 0.0), (115.0, 10.0), ())


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_on_a_straight_corridor_bound_and_reference_are_the_bang_bang_time(vehicle: str) -> None:
    m = corridor()
    spec = spec_for(vehicle)
    analytic = straight_line_time(110.0 - m.goal_radius, spec)  # full throttle from rest to the goal radius
    assert lower_bound_s(m, vehicle) == pytest.approx(analytic - STEP_ALLOWANCE, abs=1e-6)
    ref = build_reference(m, vehicle)
    assert ref.method == "ocp" and ref.optimiser_s is not None
    margin = ReferenceConfig().drone.goal_margin if vehicle == "drone" else ReferenceConfig().car.goal_margin
    # The optimiser stops `margin` inside the goal radius: full throttle over that distance (the drone's dynamics
    # are discretised exactly; the car's knots are 2 m apart with the drag at each interval's end speed, ~1 % slow).
    rel = 1e-3 if vehicle == "drone" else 0.015
    assert ref.optimiser_s == pytest.approx(straight_line_time(110.0 - m.goal_radius + margin, spec), rel=rel)
    assert ref.reference_s is not None and analytic - STEP_ALLOWANCE <= ref.reference_s <= analytic + 0.1
    assert ref.crashes == 0


def test_drone_on_a_hairpin_is_above_the_bound_and_within_2_percent_of_the_fine_grid() -> None:
    m = hairpin()
    line_cfg = ReferenceConfig()
    fine_cfg = dataclasses.replace(line_cfg, drone=DroneOcpConfig(interval=0.04))
    ref = build_reference(m, "drone", line_cfg)
    fine = build_reference(m, "drone", fine_cfg)
    assert ref.optimiser_s is not None and fine.optimiser_s is not None
    assert abs(ref.optimiser_s - fine.optimiser_s) <= 0.02 * fine.optimiser_s
    lb = lower_bound_s(m, "drone")
    assert lb < fine.optimiser_s and ref.reference_s is not None and lb < ref.reference_s


def test_car_on_a_hairpin_is_above_the_bound_and_within_2_percent_of_the_fine_grid() -> None:
    m = hairpin()
    ref = build_reference(m, "car")
    fine = build_reference(m, "car", dataclasses.replace(ReferenceConfig(), car=CarOcpConfig(stride=1)))
    assert ref.optimiser_s is not None and fine.optimiser_s is not None
    assert abs(ref.optimiser_s - fine.optimiser_s) <= 0.02 * fine.optimiser_s
    lb = lower_bound_s(m, "car")
    assert lb < fine.optimiser_s and ref.reference_s is not None and lb < ref.reference_s


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_a_solver_failure_falls_back_to_the_profile_line(vehicle: str) -> None:
    cfg = ReferenceConfig(drone=DroneOcpConfig(max_iter=1), car=CarOcpConfig(max_iter=1))
    ref = build_reference(hairpin(), vehicle, cfg)
    assert ref.method == "profile" and ref.optimiser_s is None
    assert ref.status.startswith("IPOPT failed (Maximum_Iterations_Exceeded)") and "\n" not in ref.status
    assert ref.reference_s is not None and ref.reference_s > lower_bound_s(hairpin(), vehicle)
    assert ref.iterations == 1


def test_references_are_cached_per_map_content_vehicle_and_version(monkeypatch: pytest.MonkeyPatch) -> None:
    m = hairpin()
    first = reference_for(m, "drone")
    assert cache_path(m.fingerprint(), "drone", ReferenceConfig().version).is_file()

    def no_solve(*args: object, **kwargs: object) -> None:
        raise AssertionError("solved again")

    monkeypatch.setattr(build, "build_reference", no_solve)
    again = reference_for(m, "drone")
    assert again.reference_s == first.reference_s and again.status == first.status
    assert np.allclose(again.points, first.points, atol=1e-3)
    moved = MazeMap(m.name, m.size, m.start, (31.0, 4.0), m.obstacles)
    with pytest.raises(AssertionError, match="solved again"):
        reference_for(moved, "drone")
    other = dataclasses.replace(ReferenceConfig(), drone_cell_clearance=1.1)
    assert other.version != ReferenceConfig().version


def test_an_unreadable_cache_file_is_rebuilt() -> None:
    m = dataclasses.replace(hairpin(), goal=(29.0, 4.0))
    p = cache_path(m.fingerprint(), "drone", ReferenceConfig().version)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("{not json", encoding="utf-8")
    ref = reference_for(m, "drone")
    assert ref.reference_s is not None and math.isfinite(ref.reference_s)
    assert p.read_text(encoding="utf-8").startswith("{")
