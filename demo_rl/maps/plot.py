"""Matplotlib pictures of maps: obstacles, start, goal, planned checkpoints (and optional driven paths)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from demo_rl.geometry import FloatArray
from demo_rl.maps.model import MazeMap
from demo_rl.planning.planner import densify, plan_path
from demo_rl.vehicles import DEFAULT_VEHICLE, spec_for


def draw_map(
    ax: Any,
    m: MazeMap,
    checkpoints: FloatArray | None = None,
    extra_obstacles: tuple[FloatArray, ...] = (),
    waypoints: FloatArray | None = None,
) -> None:
    """Draw ``m`` on a matplotlib axes (equal aspect, metres)."""
    from matplotlib.patches import Circle, FancyArrow, Polygon, Rectangle

    w, h = m.size
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=2.5, edgecolor="#333"))
    for poly in m.obstacles:
        ax.add_patch(Polygon(poly, closed=True, facecolor="#4a4a55", edgecolor="none"))
    for poly in extra_obstacles:
        ax.add_patch(Polygon(poly, closed=True, facecolor="#d07828", edgecolor="none"))
    if waypoints is not None:
        ax.plot(waypoints[:, 0], waypoints[:, 1], color="#ec70c8", lw=0.8, ls="--", zorder=2)
    if checkpoints is not None:
        for x, y in checkpoints:
            ax.add_patch(Circle((x, y), 0.9, fill=False, edgecolor="#ec70c8", lw=1.4, zorder=3))
    s = m.start
    L = max(2.5, 0.04 * max(w, h))
    ax.add_patch(
        FancyArrow(
            s.x,
            s.y,
            L * math.cos(s.heading),
            L * math.sin(s.heading),
            width=0.35 * L / 2.5,
            color="#1e5ac8",
            zorder=4,
            length_includes_head=True,
        )
    )
    ax.add_patch(Circle(m.goal, m.goal_radius, fill=False, edgecolor="#28aa50", lw=2.0, zorder=4))
    ax.plot([m.goal[0]], [m.goal[1]], marker="*", color="#28aa50", ms=10, zorder=4)
    ax.set_xlim(-1, w + 1)
    ax.set_ylim(-1, h + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def save_map_picture(m: MazeMap, out: str | Path, vehicle: str = DEFAULT_VEHICLE, dpi: int = 120) -> Path:
    """Write a PNG of ``m`` with the checkpoints planned for ``vehicle``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plan = plan_path(m, spec_for(vehicle).planning_clearance)
    cps = densify(plan.waypoints, 6.0)
    w, h = m.size
    fig, ax = plt.subplots(figsize=(7.0, 7.0 * h / w + 0.6))
    draw_map(ax, m, cps, waypoints=plan.waypoints)
    ax.set_title(f"map {m.name}: {len(m.obstacles)} obstacles, path {plan.length:.1f} m ({vehicle})")
    fig.tight_layout()
    p = Path(out)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    return p


__all__ = ["draw_map", "save_map_picture"]
