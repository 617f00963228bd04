"""Gymnasium environments: physics (pymunk), vehicles, lidar and the maze task.

The heavy modules are imported lazily; ``import demo_rl`` only registers the env ids.
"""

from __future__ import annotations

from typing import Any

__all__ = ["CarMazeEnv", "DroneMazeEnv", "MazeEnv"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from demo_rl.envs import maze_env

        return getattr(maze_env, name)
    raise AttributeError(name)
