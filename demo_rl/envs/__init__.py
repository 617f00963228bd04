"""Gymnasium environments: physics (pymunk), vehicles, lidar and the maze task.

:mod:`~demo_rl.envs.base` holds the task shared by both vehicles, :mod:`~demo_rl.envs.car` and
:mod:`~demo_rl.envs.drone` the vehicles' envs, :mod:`~demo_rl.envs.registration` the env ids and
:func:`~demo_rl.envs.registration.env_class`. The heavy modules are imported lazily; ``import demo_rl`` only
registers the env ids.
"""

from __future__ import annotations

from typing import Any

from demo_rl.vehicles import VEHICLE_TABLE

__all__ = ["CarMazeEnv", "DroneMazeEnv", "MazeEnv"]

_MODULES = {
    **{info.env_entry.partition(":")[2]: info.env_entry.partition(":")[0] for info in VEHICLE_TABLE.values()},
    "MazeEnv": "demo_rl.envs.base",
}


def __getattr__(name: str) -> Any:
    if name in _MODULES:
        import importlib

        return getattr(importlib.import_module(_MODULES[name]), name)
    raise AttributeError(name)
