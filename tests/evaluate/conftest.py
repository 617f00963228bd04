"""The small maps of the driver tests."""

from __future__ import annotations

from tests.drivers.conftest import wall_map

__all__ = ["wall_map"]
