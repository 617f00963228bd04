"""The fixed choices of command-line options, as enums, so that ``--help`` lists them (``<car|drone>``)."""

from __future__ import annotations

import enum

from demo_rl.vehicles import VEHICLE_TABLE

CAR, DRONE = VEHICLE_TABLE.values()


class Vehicle(enum.StrEnum):
    """``--vehicle``: which vehicle (the names of :data:`demo_rl.vehicles.VEHICLE_TABLE`)."""

    car = CAR.name
    drone = DRONE.name


class VehicleOrAll(enum.StrEnum):
    """``maps check --vehicle``: one vehicle, or both."""

    car = CAR.name
    drone = DRONE.name
    all = "all"


class Backend(enum.StrEnum):
    """``ablate --backend``: where the cells run."""

    local = "local"
    ray = "ray"


__all__ = ["Backend", "Vehicle", "VehicleOrAll"]
