"""Reading, validating and writing map files.

The file format (JSON, metres, radians; users and other tools write these by hand)::

    {"name": "A", "size": [width, height],
     "start": {"x": 5.0, "y": 5.0, "heading": 0.0},
     "goal": {"x": 95.0, "y": 95.0},
     "obstacles": [[[x, y], [x, y], [x, y], ...], ...],
     "goal_radius": 2.5,            # optional
     "description": "..."}          # optional

Heading 0 points along +x, counter-clockwise positive. The arena border is a wall. Obstacles are simple
polygons, convex or concave, in any vertex order. Every structural problem raises a
:class:`~demo_rl.errors.MapError` with one line naming the file and the problem; whether the vehicle can reach
the goal is checked by :func:`demo_rl.maps.checks.check_map`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.errors import MapError
from demo_rl.geometry import (
    ensure_ccw,
    find_self_intersection,
    point_polygon_distance,
    points_in_polygon,
    remove_duplicate_vertices,
    signed_area,
)
from demo_rl.maps.model import DEFAULT_GOAL_RADIUS, MazeMap, Pose

REQUIRED_KEYS = ("name", "size", "start", "goal", "obstacles")
OPTIONAL_KEYS = ("goal_radius", "description")
MAX_FILE_BYTES = 50_000_000
MAX_EXTENT = 100_000.0
"""Sizes, coordinates and the goal radius are at most this many metres in magnitude: beyond, the planner's and
the checkpoints' arithmetic overflows or the env would place millions of checkpoints (found by the map fuzzer:
a 1e308 m arena passed ``maps check`` and made ``env.reset`` fail with an OverflowError)."""
MAX_POLYGON_VERTICES = 10_000
"""Vertices of one obstacle at most (checking a polygon for self-intersections grows with the square)."""
MAX_MAP_VERTICES = 100_000
"""Vertices of all obstacles at most (the env's lidar and collision tests grow with them)."""


def _number(value: Any, where: str, limit: float | None = MAX_EXTENT) -> float:
    """A finite number of at most ``limit`` in magnitude (lengths and positions: :data:`MAX_EXTENT` metres)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"{where}: expected a number, got {json.dumps(value)[:40]}")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond float's range
        raise MapError(f"{where}: expected a finite number, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(v):
        raise MapError(f"{where}: expected a finite number, got {value}")
    if limit is not None and abs(v) > limit:
        raise MapError(f"{where}: {v:g} m is beyond the ±{limit:,.0f} m a map may span")
    return v


def _keys(obj: Any, where: str, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    if not isinstance(obj, dict):
        raise MapError(f"{where}: expected an object, got {type(obj).__name__}")
    for k in required:
        if k not in obj:
            raise MapError(f"{where}: missing key {k!r}")
    for k in obj:
        if k not in required and k not in optional:
            allowed = ", ".join((*required, *optional))
            raise MapError(f"{where}: unknown key {k!r} (allowed: {allowed})")


def map_from_dict(data: Any, source: str = "map") -> MazeMap:
    """Validate the structure of a parsed map file and build a :class:`MazeMap`.

    Args:
        data: the parsed JSON value.
        source: a name for error messages (usually the file path).

    Raises:
        MapError: the first problem found, as one line.
    """
    _keys(data, source, REQUIRED_KEYS, OPTIONAL_KEYS)
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise MapError(f"{source}: 'name' must be a non-empty string")
    size = data["size"]
    if not isinstance(size, list) or len(size) != 2:
        raise MapError(f"{source}: 'size' must be [width, height]")
    w, h = _number(size[0], f"{source}: size[0]"), _number(size[1], f"{source}: size[1]")
    if w <= 0 or h <= 0:
        raise MapError(f"{source}: 'size' must be positive, got [{w:g}, {h:g}]")
    _keys(data["start"], f"{source}: start", ("x", "y", "heading"))
    start = Pose(
        _number(data["start"]["x"], f"{source}: start.x"),
        _number(data["start"]["y"], f"{source}: start.y"),
        _number(data["start"]["heading"], f"{source}: start.heading", limit=None),
    )
    _keys(data["goal"], f"{source}: goal", ("x", "y"))
    goal = (_number(data["goal"]["x"], f"{source}: goal.x"), _number(data["goal"]["y"], f"{source}: goal.y"))
    goal_radius = DEFAULT_GOAL_RADIUS
    if "goal_radius" in data:
        goal_radius = _number(data["goal_radius"], f"{source}: goal_radius")
        if goal_radius <= 0:
            raise MapError(f"{source}: goal_radius must be positive, got {goal_radius:g}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise MapError(f"{source}: 'description' must be a string")
    raw_obstacles = data["obstacles"]
    if not isinstance(raw_obstacles, list):
        raise MapError(f"{source}: 'obstacles' must be a list of polygons")
    obstacles = []
    total = 0
    for i, poly in enumerate(raw_obstacles):
        where = f"{source}: obstacles[{i}]"
        if not isinstance(poly, list):
            raise MapError(f"{where}: expected a list of [x, y] vertices")
        if len(poly) > MAX_POLYGON_VERTICES:
            raise MapError(f"{where}: {len(poly)} vertices, more than the {MAX_POLYGON_VERTICES:,} a polygon may have")
        total += len(poly)
        if total > MAX_MAP_VERTICES:
            raise MapError(f"{where}: the obstacles have more than the {MAX_MAP_VERTICES:,} vertices a map may have")
        pts = []
        for j, v in enumerate(poly):
            if not isinstance(v, list) or len(v) != 2:
                raise MapError(f"{where}[{j}]: a vertex must be [x, y]")
            pts.append((_number(v[0], f"{where}[{j}][0]"), _number(v[1], f"{where}[{j}][1]")))
        arr = remove_duplicate_vertices(np.array(pts, dtype=np.float64).reshape(-1, 2))
        if len(arr) < 3:
            raise MapError(f"{where}: a polygon needs at least 3 distinct vertices, got {len(arr)}")
        if np.linalg.matrix_rank(arr - arr.mean(axis=0), tol=1e-9) < 2:
            raise MapError(f"{where}: polygon has zero area (all vertices on one line)")
        hit = find_self_intersection(arr)
        if hit is not None:
            raise MapError(f"{where}: polygon is self-intersecting (edges {hit[0]} and {hit[1]} cross)")
        if abs(signed_area(arr)) < 1e-9:
            raise MapError(f"{where}: polygon has zero area")
        obstacles.append(ensure_ccw(arr))
    m = MazeMap(name, (w, h), start, goal, tuple(obstacles), goal_radius, description)
    check_placement(m, source)
    return m


def check_placement(m: MazeMap, source: str = "map") -> None:
    """Check that start and goal lie inside the arena and outside every obstacle."""
    for label, (x, y) in (("start", (m.start.x, m.start.y)), ("goal", m.goal)):
        if not (0.0 < x < m.width and 0.0 < y < m.height):
            raise MapError(
                f"{source}: {label} ({x:g}, {y:g}) is outside the arena [0, {m.width:g}] × [0, {m.height:g}]"
            )
        p = np.array([[x, y]])
        for i, poly in enumerate(m.obstacles):
            if points_in_polygon(p, poly)[0] or point_polygon_distance(p, poly)[0] < 1e-9:
                raise MapError(f"{source}: {label} ({x:g}, {y:g}) is inside obstacles[{i}]")


def load_map(path: str | Path) -> MazeMap:
    """Read and validate a map file (structure and placement; see :func:`demo_rl.maps.checks.check_map`)."""
    p = Path(path)
    try:
        if p.stat().st_size > MAX_FILE_BYTES:
            raise MapError(f"{p}: file is too large for a map ({p.stat().st_size} bytes)")
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MapError(f"{p}: no such map file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{p}: cannot read map file ({exc})") from None
    return map_from_dict(_parse(text, str(p)), str(p))


def map_from_json(text: str, source: str = "map") -> MazeMap:
    """Parse and validate map JSON text (e.g. stored with a recorded episode)."""
    return map_from_dict(_parse(text, source), source)


def _parse(text: str, source: str) -> Any:
    """The JSON value of ``text``, or a one-line :class:`MapError`."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise MapError(f"{source}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    except RecursionError:  # json's decoder recurses per nesting level (found by the map fuzzer)
        raise MapError(f"{source}: invalid map JSON, arrays or objects nested too deeply") from None


def save_map(m: MazeMap, path: str | Path) -> Path:
    """Write ``m`` as a map file."""
    p = Path(path)
    p.write_text(m.to_json(indent=1) + "\n", encoding="utf-8")
    return p
