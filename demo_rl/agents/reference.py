"""The reference tracker as an agent: the agent ``reference`` drives each map's near-time-optimal line.

The line is built (CasADi/IPOPT, :mod:`demo_rl.reference.build`) at the first episode on a map and cached; the
tracking controllers are :mod:`demo_rl.reference.tracker`'s.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.reference.build import reference_for
from demo_rl.reference.tracker import ReferenceCarDriver, ReferenceDroneDriver, tracker_for


class ReferenceAgent:
    """The agent ``reference``: drives each map's cached (or freshly built) reference line.

    Args:
        vehicle: "car" or "drone".
    """

    def __init__(self, vehicle: str) -> None:
        self.vehicle = vehicle
        self._driver: ReferenceCarDriver | ReferenceDroneDriver | None = None

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Look up the reference of the env's map and start tracking it."""
        ref = reference_for(env.unwrapped.maze_map, self.vehicle)  # type: ignore[attr-defined]
        self._driver = tracker_for(self.vehicle, ref.points, ref.speed, ref.tracker)
        self._driver.reset(env)

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """The tracker's action."""
        assert self._driver is not None, "reset(env) first"
        return self._driver.act(obs, env)


__all__ = ["ReferenceAgent"]
