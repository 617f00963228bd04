"""Full map checks: structure (see :mod:`demo_rl.maps.io`) plus "can the vehicle reach the goal"."""

from __future__ import annotations

from pathlib import Path

from demo_rl.errors import MapError, PlanningError
from demo_rl.maps.builtin import resolve_map
from demo_rl.maps.model import MazeMap
from demo_rl.planning.planner import plan_path
from demo_rl.vehicles import VEHICLES, spec_for


def check_map(m: MazeMap, vehicles: tuple[str, ...] = VEHICLES, source: str | None = None) -> None:
    """Raise :class:`MapError` if the planner finds no path from start to goal for one of ``vehicles``."""
    src = source or m.name
    for v in vehicles:
        spec = spec_for(v)
        try:
            plan_path(m, spec.planning_clearance)
        except PlanningError as exc:
            raise MapError(f"{src}: no path from start to goal for the {v}: {exc}") from None


def check_map_file(path: str | Path, vehicles: tuple[str, ...] = VEHICLES) -> MazeMap:
    """Load ``path`` and run every check; return the map."""
    m = resolve_map(path)
    check_map(m, vehicles, source=str(path))
    return m
