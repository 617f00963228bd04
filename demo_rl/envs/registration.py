"""Registration of the demo-rl environment ids with Gymnasium (idempotent, no heavy imports), and the env class
of each vehicle."""

from __future__ import annotations

from typing import TYPE_CHECKING

import gymnasium

from demo_rl.vehicles import VEHICLE_TABLE, load_entry, vehicle_info

if TYPE_CHECKING:
    from demo_rl.envs.base import MazeEnv

ENV_IDS = {name: info.env_id for name, info in VEHICLE_TABLE.items()}
"""The gym id of every vehicle's env (``demo_rl/CarMaze-v0``, ``demo_rl/DroneMaze-v0``)."""
ENTRY_POINTS = {info.env_id: info.env_entry for info in VEHICLE_TABLE.values()}
"""Each env id's class, as ``"module:Class"``."""


def register_envs() -> None:
    """Register ``demo_rl/CarMaze-v0`` and ``demo_rl/DroneMaze-v0`` unless they already are."""
    for env_id, entry_point in ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            # The 150 s limit is enforced by the env itself (truncation on simulated time), so no
            # TimeLimit wrapper is added here.
            gymnasium.register(id=env_id, entry_point=entry_point, disable_env_checker=False)


def env_class(vehicle: str) -> type[MazeEnv]:
    """The env class of ``vehicle`` (the table's entry point, imported now).

    Raises:
        ConfigError: an unknown vehicle.
    """
    cls: type[MazeEnv] = load_entry(vehicle_info(vehicle).env_entry)
    return cls
