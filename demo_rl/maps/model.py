"""The in-memory map model.

A map is a rectangular arena ``[0, width] × [0, height]`` (metres) whose border is a wall, a start pose, a goal
point and a list of simple polygonal obstacles (convex or concave). Obstacles are stored counter-clockwise
whatever order the file used.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from demo_rl.geometry import FloatArray, ensure_ccw, remove_duplicate_vertices

DEFAULT_GOAL_RADIUS = 2.5
"""Distance (m) from the goal at which it counts as reached, when the map does not say."""


@dataclass(frozen=True)
class Pose:
    """A planar pose: position (m) and heading (rad, 0 along +x, counter-clockwise positive)."""

    x: float
    y: float
    heading: float = 0.0


@dataclass(frozen=True, eq=False)
class MazeMap:
    """An obstacle maze.

    Attributes:
        name: a short name ("A", "random-…", a file stem).
        size: arena ``(width, height)`` in metres.
        start: the vehicle's start pose.
        goal: the goal point ``(x, y)``.
        obstacles: counter-clockwise ``(k, 2)`` vertex arrays, k ≥ 3.
        goal_radius: distance (m) at which the goal counts as reached.
        description: free text.
    """

    name: str
    size: tuple[float, float]
    start: Pose
    goal: tuple[float, float]
    obstacles: tuple[FloatArray, ...] = field(default_factory=tuple)
    goal_radius: float = DEFAULT_GOAL_RADIUS
    description: str = ""

    @property
    def width(self) -> float:
        """Arena width (m)."""
        return self.size[0]

    @property
    def height(self) -> float:
        """Arena height (m)."""
        return self.size[1]

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready dict in the map file format (optional keys only when they differ from defaults)."""
        d: dict[str, Any] = {
            "name": self.name,
            "size": [float(self.size[0]), float(self.size[1])],
            "start": {
                "x": float(self.start.x),
                "y": float(self.start.y),
                "heading": float(self.start.heading),
            },
            "goal": {"x": float(self.goal[0]), "y": float(self.goal[1])},
            "obstacles": [[[round(float(x), 6), round(float(y), 6)] for x, y in poly] for poly in self.obstacles],
        }
        if self.goal_radius != DEFAULT_GOAL_RADIUS:
            d["goal_radius"] = float(self.goal_radius)
        if self.description:
            d["description"] = self.description
        return d

    def to_json(self, indent: int | None = None) -> str:
        """The map as JSON text in the file format."""
        return json.dumps(self.to_dict(), indent=indent)

    def as_stored(self) -> MazeMap:
        """The map as its file stores it (:meth:`to_dict`: vertices rounded to 1e-6 m, then, as
        :func:`demo_rl.maps.io.map_from_dict` reads them, duplicates removed and counter-clockwise), unchecked."""
        obstacles = tuple(
            ensure_ccw(remove_duplicate_vertices(np.array(poly, dtype=np.float64).reshape(-1, 2)))
            for poly in self.to_dict()["obstacles"]
        )
        return self.with_obstacles(obstacles)

    def with_start(self, start: Pose) -> MazeMap:
        """A copy with another start pose."""
        return MazeMap(self.name, self.size, start, self.goal, self.obstacles, self.goal_radius, self.description)

    def with_obstacles(self, obstacles: tuple[FloatArray, ...], name: str | None = None) -> MazeMap:
        """A copy with another obstacle list."""
        return MazeMap(
            name or self.name, self.size, self.start, self.goal, obstacles, self.goal_radius, self.description
        )

    def fingerprint(self) -> str:
        """A short stable hash of the map's geometry (used in run metadata and caches)."""
        import hashlib

        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]

    @property
    def start_xy(self) -> FloatArray:
        """The start position as an array."""
        return np.array([self.start.x, self.start.y], dtype=np.float64)

    @property
    def goal_xy(self) -> FloatArray:
        """The goal position as an array."""
        return np.array(self.goal, dtype=np.float64)


def wrap_angle(a: float) -> float:
    """Wrap an angle to ``(-π, π]``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
