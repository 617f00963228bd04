"""Registration of the demo-rl environment ids with Gymnasium (idempotent, no heavy imports)."""

from __future__ import annotations

import gymnasium

CAR_ENV_ID = "demo_rl/CarMaze-v0"
DRONE_ENV_ID = "demo_rl/DroneMaze-v0"
ENV_IDS = {"car": CAR_ENV_ID, "drone": DRONE_ENV_ID}


def register_envs() -> None:
    """Register ``demo_rl/CarMaze-v0`` and ``demo_rl/DroneMaze-v0`` unless they already are."""
    specs = {
        CAR_ENV_ID: "demo_rl.envs.maze_env:CarMazeEnv",
        DRONE_ENV_ID: "demo_rl.envs.maze_env:DroneMazeEnv",
    }
    for env_id, entry_point in specs.items():
        if env_id not in gymnasium.registry:
            # The 150 s limit is enforced by the env itself (truncation on simulated time), so no
            # TimeLimit wrapper is added here.
            gymnasium.register(id=env_id, entry_point=entry_point, disable_env_checker=False)
