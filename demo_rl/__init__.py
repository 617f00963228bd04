"""demo-rl: teach vehicles to drive obstacle mazes from demonstrations, then make them fast with PPO.

Importing the package registers the environments ``demo_rl/CarMaze-v0`` and ``demo_rl/DroneMaze-v0``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from demo_rl.envs.registration import register_envs

register_envs()

__all__ = ["__version__"]
