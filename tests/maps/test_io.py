import copy
import json
from pathlib import Path

import pytest

from demo_rl.errors import MapError
from demo_rl.maps.builtin import BUILTIN_NAMES, builtin_map, resolve_map
from demo_rl.maps.checks import check_map
from demo_rl.maps.io import load_map, map_from_dict, save_map


def test_minimal_file_loads(map_file: Path) -> None:
    m = load_map(map_file)
    assert m.name == "tiny" and m.size == (40.0, 30.0)
    assert len(m.obstacles) == 1 and m.goal_radius == 2.5


def test_round_trip(tmp_path: Path, map_file: Path) -> None:
    m = load_map(map_file)
    m2 = load_map(save_map(m, tmp_path / "copy.json"))
    assert m2.to_dict() == m.to_dict()


def test_any_vertex_order_gives_the_same_map(map_dict: dict) -> None:
    cw = copy.deepcopy(map_dict)
    cw["obstacles"][0] = cw["obstacles"][0][::-1]
    assert map_from_dict(cw).to_dict()["obstacles"] == map_from_dict(map_dict).to_dict()["obstacles"]


def _broken(map_dict: dict, path: tuple, value: object) -> dict:
    d = copy.deepcopy(map_dict)
    target = d
    for k in path[:-1]:
        target = target[k]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return d


@pytest.mark.parametrize(
    "path, value, message",
    [
        (("goal",), KeyError, "missing key 'goal'"),
        (("colour",), "red", "unknown key 'colour'"),
        (("start", "speed"), 3, "start: unknown key 'speed'"),
        (("start", "x"), "four", "start.x: expected a number"),
        (("size",), [40], "'size' must be [width, height]"),
        (("size",), [40, -3], "'size' must be positive"),
        (("obstacles", 0), [[1, 1], [2, 2]], "at least 3 distinct vertices"),
        (("obstacles", 0), [[18, 0], [22, 20], [22, 0], [18, 20]], "self-intersecting"),
        (("obstacles", 0), [[1, 1], [2, 2], [3, 3]], "zero area"),
        (("obstacles", 0, 1), [22, "x"], "expected a number"),
        (("start", "x"), 20, "start (20, 15) is inside obstacles[0]"),
        (("goal", "x"), 45, "goal (45, 15) is outside the arena"),
        (("name",), "", "'name' must be a non-empty string"),
    ],
)
def test_validation_errors_are_one_line(map_dict: dict, path: tuple, value: object, message: str) -> None:
    with pytest.raises(MapError) as exc:
        map_from_dict(_broken(map_dict, path, value), "m.json")
    text = str(exc.value)
    assert message in text and "\n" not in text and text.startswith("m.json")


def test_invalid_json_names_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.json"
    p.write_text('{"name": "x",\n "size": [1, 2,,]}')
    with pytest.raises(MapError, match=r"invalid JSON at line 2"):
        load_map(p)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="no such map file"):
        load_map(tmp_path / "nope.json")


def test_unreachable_goal_is_reported(map_dict: dict) -> None:
    d = copy.deepcopy(map_dict)
    d["obstacles"] = [[[18, 0], [22, 0], [22, 30], [18, 30]]]  # wall across the arena
    with pytest.raises(MapError, match="no path from start to goal for the car"):
        check_map(map_from_dict(d))


def test_gap_narrower_than_the_car_is_unreachable_for_car_only(map_dict: dict) -> None:
    d = copy.deepcopy(map_dict)
    # A 2.8 m gap: wide enough for the drone (2 × 1.2 m clearance), too narrow for the car (2 × 1.6 m).
    d["obstacles"] = [
        [[18, 0], [22, 0], [22, 13.6], [18, 13.6]],
        [[18, 16.4], [22, 16.4], [22, 30], [18, 30]],
    ]
    m = map_from_dict(d)
    check_map(m, ("drone",))
    with pytest.raises(MapError, match="for the car"):
        check_map(m, ("car",))


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_builtin_maps_are_valid_and_solvable(name: str) -> None:
    m = builtin_map(name)
    check_map(m)
    assert resolve_map(name.lower()) is m


def test_resolve_unknown_map() -> None:
    with pytest.raises(MapError, match="unknown map 'Z'"):
        resolve_map("Z")


def test_builtin_file_shape_is_exactly_the_documented_format() -> None:
    from importlib import resources

    for name in BUILTIN_NAMES:
        data = json.loads(resources.files("demo_rl.maps").joinpath("builtin", f"{name}.json").read_text())
        assert set(data) <= {"name", "size", "start", "goal", "obstacles", "description", "goal_radius"}


def test_inputs_the_fuzzer_found_are_one_line_errors(tmp_path: Path, map_dict: dict) -> None:
    """Deep nesting was a RecursionError, a 1e308 m arena passed the checks and broke env.reset, and a
    10,000-vertex polygon took minutes to check (tests/reliability/test_fuzz_maps.py)."""
    import math
    import time

    p = tmp_path / "m.json"
    p.write_text('{"name": "n", "size": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(MapError, match="nested too deeply"):
        load_map(p)
    p.write_text(json.dumps({**map_dict, "size": [1e308, 1e308]}))
    with pytest.raises(MapError, match="beyond the ±100,000 m"):
        load_map(p)
    p.write_text(json.dumps({**map_dict, "goal": {"x": 10**400, "y": 3}}))
    with pytest.raises(MapError, match="finite number"):
        load_map(p)
    n = 10_000
    circle = [[30 + 3 * math.cos(2 * math.pi * i / n), 25 + 3 * math.sin(2 * math.pi * i / n)] for i in range(n)]
    p.write_text(json.dumps({**map_dict, "size": [40, 30], "obstacles": [circle]}))
    t0 = time.perf_counter()
    assert len(load_map(p).obstacles[0]) == n
    assert time.perf_counter() - t0 < 20  # was minutes
    p.write_text(json.dumps({**map_dict, "obstacles": [[*circle, *circle[:5]]]}))
    with pytest.raises(MapError, match="more than the 10,000 a polygon may have"):
        load_map(p)
