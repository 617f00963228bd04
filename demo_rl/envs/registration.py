"""Registration of the demo-rl environment ids with Gymnasium (idempotent, no heavy imports), and the env class
of each vehicle."""

from __future__ import annotations

from typing import TYPE_CHECKING

import gymnasium

from demo_rl.errors import ConfigError

if TYPE_CHECKING:
    from demo_rl.envs.base import MazeEnv

CAR_ENV_ID = "demo_rl/CarMaze-v0"
DRONE_ENV_ID = "demo_rl/DroneMaze-v0"
ENV_IDS = {"car": CAR_ENV_ID, "drone": DRONE_ENV_ID}
ENTRY_POINTS = {CAR_ENV_ID: "demo_rl.envs.car:CarMazeEnv", DRONE_ENV_ID: "demo_rl.envs.drone:DroneMazeEnv"}


def register_envs() -> None:
    """Register ``demo_rl/CarMaze-v0`` and ``demo_rl/DroneMaze-v0`` unless they already are."""
    for env_id, entry_point in ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            # The 150 s limit is enforced by the env itself (truncation on simulated time), so no
            # TimeLimit wrapper is added here.
            gymnasium.register(id=env_id, entry_point=entry_point, disable_env_checker=False)


def env_class(vehicle: str) -> type[MazeEnv]:
    """The env class of ``vehicle`` (``"car"`` or ``"drone"``).

    Raises:
        ConfigError: an unknown vehicle.
    """
    if vehicle == "car":
        from demo_rl.envs.car import CarMazeEnv

        return CarMazeEnv
    if vehicle == "drone":
        from demo_rl.envs.drone import DroneMazeEnv

        return DroneMazeEnv
    raise ConfigError(f"unknown vehicle {vehicle!r} (expected 'car' or 'drone')")
