"""The "lidar": distances to the nearest obstacle edge along fixed directions in the vehicle frame.

One compiled kernel casts all rays against all obstacle edges (arena walls included). Obstacles whose bounding
box lies beyond the ray range are skipped as a whole, so the cost grows with the obstacles near the vehicle,
not with the map. :func:`reference_lidar` is the straightforward pymunk version (one ``segment_query_first``
per ray) kept for the benchmark and the equivalence test.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from demo_rl.geometry import FloatArray

CAR_FRONT_RAYS = 9
CAR_BACK_RAYS = 3


def car_ray_angles() -> FloatArray:
    """12 car rays (rad, vehicle frame, 0 = forward, CCW): 9 over the front half-plane, 3 at the back."""
    front = np.linspace(-math.pi / 2, math.pi / 2, CAR_FRONT_RAYS)
    back = math.pi + np.array([-math.pi / 6, 0.0, math.pi / 6])
    return np.concatenate([front, back])


def drone_ray_angles(n: int = 24) -> FloatArray:
    """``n`` evenly spaced drone rays (rad), starting along +x."""
    return np.asarray(np.arange(n) * (2 * math.pi / n), dtype=np.float64)


@numba.njit(cache=True, nogil=True)
def cast_rays(
    ox: float,
    oy: float,
    heading: float,
    angles: np.ndarray,
    max_range: float,
    edge_a: np.ndarray,
    edge_b: np.ndarray,
    poly_start: np.ndarray,
    poly_box: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write into ``out`` the distance along each ray (``max_range`` if nothing is hit)."""
    n = angles.shape[0]
    dxs = np.empty(n)
    dys = np.empty(n)
    for r in range(n):
        dxs[r] = math.cos(heading + angles[r])
        dys[r] = math.sin(heading + angles[r])
        out[r] = max_range
    for p in range(poly_box.shape[0]):
        # Distance from the origin to the polygon's box: skip boxes out of range.
        bx = max(poly_box[p, 0] - ox, 0.0, ox - poly_box[p, 2])
        by = max(poly_box[p, 1] - oy, 0.0, oy - poly_box[p, 3])
        if bx * bx + by * by > max_range * max_range:
            continue
        for e in range(poly_start[p], poly_start[p + 1]):
            ax, ay = edge_a[e, 0] - ox, edge_a[e, 1] - oy
            ex, ey = edge_b[e, 0] - edge_a[e, 0], edge_b[e, 1] - edge_a[e, 1]
            for r in range(n):
                dx, dy = dxs[r], dys[r]
                den = dx * ey - dy * ex
                if den == 0.0:
                    continue
                t = (ax * ey - ay * ex) / den  # distance along the ray
                if t < 0.0 or t >= out[r]:
                    continue
                u = (ax * dy - ay * dx) / den  # position along the edge
                if 0.0 <= u <= 1.0:
                    out[r] = t


def reference_lidar(
    space: object,
    x: float,
    y: float,
    heading: float,
    angles: FloatArray,
    max_range: float,
    shape_filter: object,
) -> FloatArray:
    """The straightforward lidar: one pymunk ``segment_query_first`` per ray (for benchmarks and tests)."""
    out = np.empty(len(angles))
    for i, a in enumerate(angles):
        ex = x + max_range * math.cos(heading + a)
        ey = y + max_range * math.sin(heading + a)
        hit = space.segment_query_first((x, y), (ex, ey), 0.0, shape_filter)  # type: ignore[attr-defined]
        out[i] = max_range if hit is None else hit.alpha * max_range
    return out
