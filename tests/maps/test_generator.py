import math

import numpy as np
import pytest

from demo_rl.errors import ConfigError
from demo_rl.geometry import points_in_polygon
from demo_rl.maps.checks import check_map
from demo_rl.maps.generator import GeneratorConfig, generate_map
from demo_rl.planning.planner import plan_path
from demo_rl.vehicles import spec_for


def test_same_seed_same_map() -> None:
    a, b = generate_map(11, 0.7, "car"), generate_map(11, 0.7, "car")
    assert a.to_json() == b.to_json()
    assert generate_map(12, 0.7, "car").to_json() != a.to_json()


def test_generator_object_is_accepted() -> None:
    a = generate_map(np.random.default_rng(5), 0.4)
    b = generate_map(np.random.default_rng(5), 0.4)
    assert a.to_json() == b.to_json()


@pytest.mark.parametrize("vehicle", ["car", "drone"])
@pytest.mark.parametrize("difficulty", [0.0, 0.5, 1.0])
def test_generated_maps_are_solvable(vehicle: str, difficulty: float) -> None:
    for seed in range(8):
        m = generate_map(seed, difficulty, vehicle)
        check_map(m, (vehicle,))
        for poly in m.obstacles:
            assert not points_in_polygon(np.array([m.start_xy, m.goal_xy]), poly).any()


def test_difficulty_raises_density() -> None:
    def covered(d: float) -> float:
        rng = np.random.default_rng(0)
        pts = rng.uniform(0, 80, size=(4000, 2))
        fr = []
        for seed in range(5):
            m = generate_map(seed, d)
            inside = np.zeros(len(pts), dtype=bool)
            for poly in m.obstacles:
                inside |= points_in_polygon(pts, poly)
            fr.append(inside.mean())
        return float(np.mean(fr))

    assert covered(0.0) < 0.06 < covered(0.5) < covered(1.0)


def test_easy_maps_face_the_path_hard_maps_do_not() -> None:
    def deviation(d: float) -> float:
        devs = []
        for seed in range(20):
            m = generate_map(seed, d)
            wp = plan_path(m, spec_for("car").planning_clearance).waypoints
            path_dir = math.atan2(*(wp[1] - wp[0])[::-1])
            devs.append(abs((m.start.heading - path_dir + math.pi) % (2 * math.pi) - math.pi))
        return float(np.max(devs))

    assert deviation(0.0) < 1e-6
    assert deviation(1.0) > math.pi / 2


def test_bad_difficulty_and_config() -> None:
    with pytest.raises(ConfigError, match="difficulty must be in"):
        generate_map(0, 1.5)
    with pytest.raises(ConfigError, match="obstacle_density"):
        GeneratorConfig(obstacle_density=0.9)


def test_serpentine_maps_double_back_around_walls() -> None:
    cfg = GeneratorConfig(serpentine_fraction=1.0)
    for seed, vehicle in [(1, "car"), (2, "drone"), (3, "car")]:
        m = generate_map(seed, 0.8, vehicle, cfg)
        assert m.name.startswith("serpentine-") and m.to_json() == generate_map(seed, 0.8, vehicle, cfg).to_json()
        check_map(m)
        walls = [p for p in m.obstacles if max(np.ptp(p, axis=0)) > 0.7 * min(m.size)]
        assert 2 <= len(walls) <= 6
        plan = plan_path(m, spec_for(vehicle).planning_clearance)
        straight = math.dist(m.start_xy, m.goal_xy)
        # The route crosses the arena once per wall, so it is several times the start–goal distance.
        assert plan.length > len(walls) * 0.6 * min(m.size) > straight
    # The default draws no serpentine and leaves the scattered maps of every seed as they were.
    assert generate_map(4242, 0.6, "car").to_json() == generate_map(4242, 0.6, "car", GeneratorConfig()).to_json()
    import hashlib

    digest = hashlib.sha256(generate_map(4242, 0.6, "car").to_json().encode()).hexdigest()
    assert digest == "bcb2f073ee3a4ab12fd7512a7e15cdf6cb81cd571c5a32637364e4c3128ef8e1"
    mixed = [generate_map(s, 0.5, "drone", GeneratorConfig(serpentine_fraction=0.5)).name for s in range(40)]
    assert 10 <= sum(n.startswith("serpentine-") for n in mixed) <= 30
    with pytest.raises(ConfigError, match="serpentine_fraction"):
        GeneratorConfig(serpentine_fraction=1.5)


def _awkward_polygons(n: int) -> list[np.ndarray]:
    """Random polygons on a coarse grid (collinear runs, repeated vertices, folds, touching edges) and smooth ones,
    clipped to a 20 × 20 m arena as the generator clips its candidates."""
    rng = np.random.default_rng(7)
    out = []
    for i in range(n):
        k = int(rng.integers(3, 10))
        pts = rng.integers(-2, 12, size=(k, 2)).astype(np.float64) * 2.0 if i % 2 else rng.uniform(-3, 23, (k, 2))
        if i % 5 == 0:
            pts[int(rng.integers(0, k))] = pts[int(rng.integers(0, k))]
        out.append(np.clip(pts, 0.0, [20.0, 20.0]))
    return out


def test_compiled_candidate_tests_decide_as_the_numpy_functions() -> None:
    from demo_rl.geometry import clean_polygon, find_self_intersection, point_polygon_distance
    from demo_rl.maps import kernels

    start, goal, r = np.array([4.0, 4.0]), np.array([16.0, 12.0]), 3.0
    decided = 0
    for clipped in _awkward_polygons(3000):
        poly = kernels.clean_polygon_kernel(clipped, 1e-9)
        ref = clean_polygon(clipped)
        assert poly.shape == ref.shape and np.array_equal(poly, ref)
        if len(poly) < 3:
            continue
        near = any(
            points_in_polygon(p[None, :], poly)[0] or point_polygon_distance(p[None, :], poly)[0] < r
            for p in (start, goal)
        )
        far_vertices = min(np.min(np.linalg.norm(poly - p, axis=1)) for p in (start, goal)) >= r
        simple = find_self_intersection(poly) is None
        for vertex_test in (True, False):
            status = kernels.candidate_status(poly, *start, *goal, r, vertex_test)
            if status == kernels.UNDECIDED:
                assert not near and (far_vertices or not vertex_test)
                continue
            decided += 1
            expected = simple and not near and (far_vertices or not vertex_test)
            assert (status == kernels.ACCEPT) == expected
        s = kernels.self_intersects(poly)
        assert s == -1 or (s == 1) == (not simple)
    assert decided > 3000
