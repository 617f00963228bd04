"""The fixed choices of command-line options, as enums, so that ``--help`` lists them (``<local|ray>``); the
vehicle choices come from the vehicle registry (:data:`demo_rl.cli.options.VehicleOption`)."""

from __future__ import annotations

import enum


class Backend(enum.StrEnum):
    """``ablate --backend``: where the cells run."""

    local = "local"
    ray = "ray"


__all__ = ["Backend"]
