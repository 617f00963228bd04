"""The fixed choices of command-line options, as enums, so that ``--help`` lists them (``<car|drone>``)."""

from __future__ import annotations

import enum


class Vehicle(enum.StrEnum):
    """``--vehicle``: which vehicle."""

    car = "car"
    drone = "drone"


class VehicleOrAll(enum.StrEnum):
    """``maps check --vehicle``: one vehicle, or both."""

    car = "car"
    drone = "drone"
    all = "all"


class Backend(enum.StrEnum):
    """``ablate --backend``: where the cells run."""

    local = "local"
    ray = "ray"


__all__ = ["Backend", "Vehicle", "VehicleOrAll"]
