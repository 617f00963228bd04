"""The vehicles: their physical specifications and the one table every layer reads (a leaf module: maps,
planning, envs, drivers, agents and the CLI all import it, it imports nothing of demo-rl but the errors).

:data:`VEHICLE_TABLE` has one :class:`VehicleInfo` per vehicle: its spec, gym id and env class, heuristic driver,
the meaning of its two action components (which also gives its key map and which reference problem it solves),
its crash penalty and its curriculum. Code that sits above this module (the env classes, the drivers) is named
by entry point (``"module:attribute"``, as Gymnasium registers envs) and imported by :func:`load_entry` when
asked for. A third vehicle is one spec, one entry here and the classes it names.

All quantities are SI: metres, kilograms, seconds, newtons, radians.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Literal

from demo_rl.errors import ConfigError

Vehicle = Literal["car", "drone"]
"""The vehicle names (the keys of :data:`VEHICLE_TABLE`)."""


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


@dataclass(frozen=True)
class VehicleInfo:
    """One vehicle: everything that differs between vehicles, for every layer to read."""

    name: Vehicle
    """The vehicle's name (``--vehicle``, model cards, demo files, run folders)."""
    spec: CarSpec | DroneSpec
    """Its default physical specification."""
    steered: bool
    """True: the action is ``[throttle, steering]`` (up/down keys drive, left/right steer; the reference is a car
    problem); False: the action is a planar acceleration ``[accel_x, accel_y]`` (right/left is x, up/down is y)."""
    env_id: str
    """Its gymnasium id (registered at import of :mod:`demo_rl`)."""
    env_entry: str
    """Its env class, as ``"module:Class"``."""
    driver_entry: str
    """Its heuristic driver class (:mod:`demo_rl.drivers`), as ``"module:Class"``."""
    driver_config_entry: str
    """The heuristic driver's config class, as ``"module:Class"``."""
    action_names: tuple[str, str]
    """Names of the two action components (the page's HUD)."""
    crash_penalty: float
    """Reward lost per crash (the paper's: -3 for the car, -0.1 for the drone)."""
    lidar_observation_size: int
    """Observation length with the lidar and no extras (how a model zip without a card tells its vehicle)."""
    curriculum: str
    """Its default fine-tuning curriculum, relative to the project root."""


VEHICLE_TABLE: dict[str, VehicleInfo] = {
    info.name: info
    for info in (
        VehicleInfo(
            name="car",
            spec=CAR,
            steered=True,
            env_id="demo_rl/CarMaze-v0",
            env_entry="demo_rl.envs.car:CarMazeEnv",
            driver_entry="demo_rl.drivers.car:HeuristicCarDriver",
            driver_config_entry="demo_rl.drivers.car:CarDriverConfig",
            action_names=("Throttle", "Steering"),
            crash_penalty=3.0,
            lidar_observation_size=22,
            curriculum="pipelines/curricula/car.yaml",
        ),
        VehicleInfo(
            name="drone",
            spec=DRONE,
            steered=False,
            env_id="demo_rl/DroneMaze-v0",
            env_entry="demo_rl.envs.drone:DroneMazeEnv",
            driver_entry="demo_rl.drivers.drone:HeuristicDroneDriver",
            driver_config_entry="demo_rl.drivers.drone:DroneDriverConfig",
            action_names=("Accel x", "Accel y"),
            crash_penalty=0.1,
            lidar_observation_size=35,
            curriculum="pipelines/curricula/drone.yaml",
        ),
    )
}
"""Every vehicle by name."""

VEHICLES: tuple[Vehicle, ...] = tuple(info.name for info in VEHICLE_TABLE.values())
"""The vehicle names, in the table's order."""
DEFAULT_VEHICLE: Vehicle = VEHICLES[0]
"""The vehicle of every command and config that is not told one."""
STEERED: Vehicle = next(info.name for info in VEHICLE_TABLE.values() if info.steered)
"""The steered vehicle (the car): what the tools that exist for it alone (its reference turn-in, benchmark maps)
use."""


def unknown_vehicle(vehicle: object) -> ConfigError:
    """The one error for a vehicle that is not in the table."""
    return ConfigError(f"unknown vehicle {vehicle!r} (expected one of {', '.join(VEHICLES)})")


def vehicle_info(vehicle: str) -> VehicleInfo:
    """The table's entry for ``vehicle``.

    Raises:
        ConfigError: an unknown vehicle (:func:`unknown_vehicle`).
    """
    try:
        return VEHICLE_TABLE[vehicle]
    except (KeyError, TypeError):
        raise unknown_vehicle(vehicle) from None


def check_vehicle(vehicle: object, what: str = "vehicle") -> None:
    """Raise :func:`unknown_vehicle`'s error (prefixed by ``what`` unless it is ``vehicle``) unless ``vehicle`` is a
    vehicle name."""
    if not isinstance(vehicle, str) or vehicle not in VEHICLE_TABLE:
        err = unknown_vehicle(vehicle)
        raise err if what == "vehicle" else ConfigError(f"{what}: {err}")


def spec_for(vehicle: str) -> CarSpec | DroneSpec:
    """The default spec of ``vehicle``."""
    return vehicle_info(vehicle).spec


def load_entry(entry: str) -> Any:
    """The attribute an entry point ``"module:attribute"`` of the table names (its module imported now)."""
    module, _, attribute = entry.partition(":")
    return getattr(importlib.import_module(module), attribute)
