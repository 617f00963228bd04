"""Driven paths over the map, as in the paper's Figure 3: green where accelerating, red where braking.

The map's obstacles are dark grey (unexpected ones orange), the checkpoints pink circles, the start a blue
triangle pointing along the start heading, the goal a green star inside its radius. The path is drawn segment by
segment, green where the step accelerated (car: throttle > 0; drone: thrust along the motion > 0), red where it
braked, grey where it coasted. With a reference (:mod:`demo_rl.reference`) its tracked run is drawn under it as a
thin blue dashed line.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.maps.model import MazeMap
from demo_rl.runinfo import atomic_output, output_error

ACCELERATING = "#2ca02c"
BRAKING = "#d62728"
COASTING = "#9a9a9a"
CHECKPOINT = "#ec70c8"
OBSTACLE = "#46464f"
UNEXPECTED = "#c87828"
REFERENCE = "#3b6fd6"
DRIVE_THRESHOLD = 0.05
"""``|drive|`` below this counts as coasting."""


def plot_path(
    path: str | Path,
    maze_map: MazeMap,
    positions: FloatArray,
    drive: FloatArray,
    *,
    checkpoints: FloatArray | None = None,
    checkpoint_radius: float = 3.0,
    unexpected: Sequence[FloatArray] = (),
    title: str = "",
    reference: FloatArray | None = None,
) -> Path:
    """Write a PNG of the driven path ``positions`` (``(T + 1, 2)``) coloured by ``drive`` (``(T,)``), over the
    ``reference`` line (``(M, 2)``) if given."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Polygon, Rectangle

    w, h = maze_map.size
    scale = 9.0 / max(w, h)
    fig, ax = plt.subplots(figsize=(max(3.0, w * scale) + 0.5, max(3.0, h * scale) + 0.6), dpi=110)
    try:
        ax.add_patch(Rectangle((0, 0), w, h, fill=False, edgecolor="black", linewidth=1.5))
        for poly in maze_map.obstacles:
            ax.add_patch(Polygon(poly, closed=True, facecolor=OBSTACLE, edgecolor="none"))
        for poly in unexpected:
            ax.add_patch(Polygon(poly, closed=True, facecolor=UNEXPECTED, edgecolor="none"))
        if checkpoints is not None:
            for x, y in checkpoints:
                ax.add_patch(Circle((x, y), checkpoint_radius, fill=False, edgecolor=CHECKPOINT, linewidth=1.0))
        ax.add_patch(Circle(maze_map.goal, maze_map.goal_radius, fill=False, edgecolor=ACCELERATING, linewidth=1.5))
        ax.plot(*maze_map.goal, marker="*", markersize=14, color=ACCELERATING, linestyle="none", label="goal")
        heading = maze_map.start.heading
        ax.plot(
            maze_map.start.x,
            maze_map.start.y,
            marker=(3, 0, math.degrees(heading) - 90),
            markersize=12,
            color="#1f5fbf",
            linestyle="none",
            label="start",
        )
        if reference is not None and len(reference) >= 2:
            ref = np.asarray(reference, dtype=np.float64)
            ax.plot(ref[:, 0], ref[:, 1], color=REFERENCE, linewidth=1.2, linestyle="--", label="reference")
        pos = np.asarray(positions, dtype=np.float64)
        if len(pos) >= 2:
            d = np.asarray(drive, dtype=np.float64)[: len(pos) - 1]
            colors = np.where(d > DRIVE_THRESHOLD, ACCELERATING, np.where(d < -DRIVE_THRESHOLD, BRAKING, COASTING))
            segments = np.stack([pos[:-1], pos[1:]], axis=1)
            ax.add_collection(LineCollection(list(segments), colors=list(colors), linewidths=2.0))
        ax.plot([], [], color=ACCELERATING, label="accelerating")
        ax.plot([], [], color=BRAKING, label="braking")
        ax.plot(
            [],
            [],
            marker="o",
            markersize=8,
            markerfacecolor="none",
            color=CHECKPOINT,
            linestyle="none",
            label="checkpoints",
        )
        ax.set_xlim(-1, w + 1)
        ax.set_ylim(-1, h + 1)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        if title:
            ax.set_title(title, fontsize=10)
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
        fig.tight_layout()
        out = Path(path)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            with atomic_output(out) as tmp:  # a full disk leaves no half-written picture
                fig.savefig(tmp)
        except OSError as exc:
            raise output_error(out, exc, "the plots before it are complete") from None
    finally:
        plt.close(fig)
    return out
