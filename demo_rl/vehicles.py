"""Physical specifications of the two vehicles (a leaf module: maps, planning and envs all read it).

All quantities are SI: metres, kilograms, seconds, newtons, radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Vehicle = Literal["car", "drone"]
VEHICLES: tuple[Vehicle, ...] = ("car", "drone")


@dataclass(frozen=True)
class CarSpec:
    """A rear-wheel-drive car with a bicycle-model steering and impulse-limited tyre grip."""

    length: float = 4.0
    """Body length (m)."""
    width: float = 1.8
    """Body width (m)."""
    mass: float = 1200.0
    """Mass (kg)."""
    wheelbase: float = 2.6
    """Distance between the axles (m); the axles sit symmetrically about the centre of mass."""
    engine_force: float = 9600.0
    """Maximum forward drive force (N): 8 m/s² from standstill."""
    reverse_force: float = 4800.0
    """Maximum reverse drive force (N)."""
    brake_force: float = 14400.0
    """Maximum braking force (N): 12 m/s²."""
    drag_coefficient: float = 24.0
    """Quadratic drag (N per (m/s)²): top speed sqrt(engine_force / drag) = 20 m/s."""
    rolling_resistance: float = 120.0
    """Constant rolling resistance (N), opposing motion."""
    max_steer: float = 0.55
    """Maximum front-wheel steering angle (rad), about 31.5°."""
    grip: float = 1.05
    """Tyre friction coefficient μ: the lateral impulse per axle is capped at μ·m·g/2·dt, beyond it slides."""
    max_reverse_speed: float = 6.0
    """Reverse speed limit (m/s)."""
    planning_clearance: float = 1.6
    """Clearance the path planner keeps from obstacles (m): half the width plus a margin for the turns."""
    min_clearance: float = 0.9
    """The least distance from an obstacle the centre can have (half the width, m): used for the lower bound."""

    @property
    def top_speed(self) -> float:
        """Terminal forward speed at full throttle (m/s), ignoring rolling resistance."""
        return float((self.engine_force / self.drag_coefficient) ** 0.5)


@dataclass(frozen=True)
class DroneSpec:
    """A disc that accelerates freely in the plane with linear drag; its acceleration halves on every crash."""

    radius: float = 0.5
    """Body radius (m)."""
    mass: float = 1.5
    """Mass (kg)."""
    max_accel: float = 9.0
    """Initial maximum acceleration (m/s²); halved on every crash."""
    drag: float = 0.5
    """Linear drag rate (1/s): top speed max_accel / drag = 18 m/s."""
    planning_clearance: float = 1.2
    """Clearance the path planner keeps from obstacles (m)."""
    min_clearance: float = 0.5
    """The least distance from an obstacle the centre can have (m): used for the lower bound."""

    @property
    def top_speed(self) -> float:
        """Terminal speed at full acceleration (m/s)."""
        return self.max_accel / self.drag


CAR = CarSpec()
DRONE = DroneSpec()


def spec_for(vehicle: str) -> CarSpec | DroneSpec:
    """The default spec of ``vehicle`` ("car" or "drone")."""
    if vehicle == "car":
        return CAR
    if vehicle == "drone":
        return DRONE
    from demo_rl.errors import ConfigError

    raise ConfigError(f"unknown vehicle {vehicle!r} (expected 'car' or 'drone')")
