"""Top-down RGB frames of a maze env (PIL; used by ``render_mode="rgb_array"``, videos and the recorder)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw

if TYPE_CHECKING:
    from demo_rl.envs.base import MazeEnv

FRAME_LONG_SIDE = 640
"""Pixels along the longer side of the arena."""
BACKGROUND = (245, 245, 240)
OBSTACLE = (70, 70, 80)
UNEXPECTED = (200, 120, 40)
CHECKPOINT = (236, 112, 200)
CHECKPOINT_DONE = (240, 200, 230)
GOAL = (40, 170, 80)
VEHICLE = (30, 90, 200)
RAY = (250, 180, 60)


def render_frame(env: MazeEnv, long_side: int = FRAME_LONG_SIDE, rays: bool = True) -> np.ndarray:
    """Draw the current state of ``env`` as an ``(H, W, 3)`` uint8 array (y up)."""
    m = env.maze_map
    assert m is not None
    w, h = m.size
    scale = long_side / max(w, h)
    W, H = max(1, round(w * scale)), max(1, round(h * scale))
    img = Image.new("RGB", (W, H), BACKGROUND)
    d = ImageDraw.Draw(img)

    def px(x: float, y: float) -> tuple[float, float]:
        return (x * scale, H - y * scale)

    for poly in m.obstacles:
        d.polygon([px(*v) for v in poly], fill=OBSTACLE)
    for poly in getattr(env, "unexpected", ()):
        d.polygon([px(*v) for v in poly], fill=UNEXPECTED)
    r = max(2.0, env.config.checkpoint_radius * scale * 0.35)
    for i, (x, y) in enumerate(env.checkpoints):
        cx, cy = px(x, y)
        color = CHECKPOINT_DONE if i < env._next_cp else CHECKPOINT
        d.ellipse([cx - r, cy - r, cx + r, cy + r], outline=color, width=2)
    gx, gy = px(*m.goal)
    gr = m.goal_radius * scale
    d.ellipse([gx - gr, gy - gr, gx + gr, gy + gr], outline=GOAL, width=3)
    body = env.world_body
    x, y = body.position
    if rays:
        dist = env.lidar_distances()
        heading = env._ray_heading()
        for a, dd in zip(env.ray_angles, dist, strict=True):
            ex, ey = x + dd * math.cos(heading + a), y + dd * math.sin(heading + a)
            d.line([px(x, y), px(ex, ey)], fill=RAY, width=1)
    verts = [body.local_to_world(v) for v in getattr(env.dynamics.shape, "get_vertices", lambda: [])()]
    if verts:
        d.polygon([px(vx, vy) for vx, vy in verts], fill=VEHICLE)
    else:
        rr = env.dynamics.shape.radius * scale
        cx, cy = px(x, y)
        d.ellipse([cx - rr, cy - rr, cx + rr, cy + rr], fill=VEHICLE)
    return np.asarray(img, dtype=np.uint8)
