"""``demo_rl/DroneMaze-v0``: the drone in the maze."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from demo_rl.envs.base import MazeEnv
from demo_rl.envs.lidar import drone_ray_angles
from demo_rl.envs.physics import DroneDynamics
from demo_rl.layout import ObsField
from demo_rl.maps.model import MazeMap
from demo_rl.vehicles import DroneSpec


class DroneMazeEnv(MazeEnv):
    """Fly a drone through an obstacle maze along the planned checkpoints, as fast as possible.

    ## Description
    A disc of radius 0.5 m that accelerates in the plane with linear drag (top speed 18 m/s at the initial 9 m/s²
    maximum acceleration; see :class:`demo_rl.physics.DroneDynamics`). Its maximum acceleration halves on
    every crash. The planner keeps 1.2 m from obstacles. Maps as for ``CarMaze-v0``.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: ``[accel_x, accel_y]``, the acceleration along the world's x and y axes as a
    fraction of the current maximum; a vector longer than 1 is scaled back to length 1, so no direction is
    faster than another. NaN or infinite actions raise :class:`~demo_rl.errors.InvalidAction`.

    ## Observation Space
    ``Box(35,)`` float32, in the world-aligned frame of the drone (the drone does not rotate; "forward" is +x,
    "lateral" +y):

    | index | content | scaling |
    |---|---|---|
    | 0–7 | next 4 checkpoints, (x, y) relative to the drone | / 25 m, clipped to ±4 |
    | 8–9 | velocity (x, y) | / 20 m/s, clipped to ±2 |
    | 10–33 | 24 lidar rays every 15°, starting along +x, CCW | distance / 30 m |
    | 34 | current maximum acceleration / initial maximum | (0, 1] |

    With ``observation={"standstill_time": True}`` one more slot, last, holds the standstill time, as for the car.

    ## Rewards
    As for the car, with -0.1 per crash.

    ## Starting State
    At the map's start position, at rest, full acceleration.

    ## Episode End
    As for the car: goal reached (terminated), stalled if ``stall_timeout_s`` is set (terminated) or 150 s
    (truncated).

    ## Arguments
    As for ``CarMaze-v0``.

    ## Info
    As for the car, plus ``max_accel`` (m/s²).

    ## Version History
    * v0: initial version.
    """

    vehicle: ClassVar[str] = "drone"
    ray_angles = drone_ray_angles(24)
    vehicle_spec: DroneSpec = DroneSpec()

    def _extra_fields(self, start: int) -> list[ObsField]:
        return [
            ObsField(
                "max_accel",
                start,
                start + 1,
                self.vehicle_spec.max_accel,
                f"current maximum acceleration / {self.vehicle_spec.max_accel:g} m/s² (halves on a crash)",
            )
        ]

    def _make_vehicle(self, m: MazeMap) -> None:
        assert self.world is not None
        self.dynamics = DroneDynamics(self.world, self.vehicle_spec, m.start.x, m.start.y)

    def _frame(self) -> tuple[float, float]:
        return 1.0, 0.0

    def _ray_heading(self) -> float:
        return 0.0

    @property
    def next_checkpoint_index(self) -> int:
        """Index into ``checkpoints`` of the next one to pass (``len(checkpoints)`` once the goal is reached)."""
        return int(self._next_cp)

    def _on_crashes(self, n: int) -> None:
        for _ in range(n):
            self.dynamics.on_crash()  # type: ignore[union-attr]

    def _observe_extra(self, obs: np.ndarray, start: int) -> None:
        obs[start] = self.dynamics.max_accel / self.vehicle_spec.max_accel  # type: ignore[union-attr]

    def _info(self) -> dict[str, Any]:
        info = super()._info()
        info["max_accel"] = float(self.dynamics.max_accel)  # type: ignore[union-attr]
        return info
