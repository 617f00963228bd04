"""Maze maps: the data model, JSON files and their validation, the random generator and the built-in maps."""

from demo_rl.maps.model import MazeMap, Pose

__all__ = ["MazeMap", "Pose"]
