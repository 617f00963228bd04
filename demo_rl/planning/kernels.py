"""Compiled (numba) kernels of the planner: node clearance and lazy A* over the visibility graph.

The visibility graph is never built in full. A* pops nodes in order of ``g + h`` (h = straight-line distance to
the goal, consistent, so the result is the exact shortest path in the graph) and only tests the visibility of an
edge ``u → v`` when it would improve ``g[v]``. An edge is visible when it is tangent to the inflated obstacle at
each end that is an obstacle corner (the reduced visibility graph: shortest paths only bend around corners) and
stays at least the clearance away from every obstacle edge.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _point_segment_dist2(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    abx, aby = bx - ax, by - ay
    apx, apy = px - ax, py - ay
    denom = abx * abx + aby * aby
    t = 0.0
    if denom > 0.0:
        t = (apx * abx + apy * aby) / denom
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    dx, dy = apx - t * abx, apy - t * aby
    return dx * dx + dy * dy


@numba.njit(cache=True, nogil=True)
def _segments_cross(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float) -> bool:
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    return ((d1 > 0.0 > d2) or (d1 < 0.0 < d2)) and ((d3 > 0.0 > d4) or (d3 < 0.0 < d4))


@numba.njit(cache=True, nogil=True)
def segment_clear(
    ax: float,
    ay: float,
    bx: float,
    by: float,
    clearance: float,
    edge_a: np.ndarray,
    edge_b: np.ndarray,
    poly_start: np.ndarray,
    poly_box: np.ndarray,
) -> bool:
    """True if segment ab keeps at least ``clearance`` from every obstacle edge."""
    c2 = clearance * clearance
    minx, maxx = min(ax, bx) - clearance, max(ax, bx) + clearance
    miny, maxy = min(ay, by) - clearance, max(ay, by) + clearance
    for p in range(poly_box.shape[0]):
        if poly_box[p, 0] > maxx or poly_box[p, 2] < minx or poly_box[p, 1] > maxy or poly_box[p, 3] < miny:
            continue
        for e in range(poly_start[p], poly_start[p + 1]):
            cx, cy = edge_a[e, 0], edge_a[e, 1]
            dx, dy = edge_b[e, 0], edge_b[e, 1]
            if max(cx, dx) < minx or min(cx, dx) > maxx or max(cy, dy) < miny or min(cy, dy) > maxy:
                continue
            if _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
                return False
            if _point_segment_dist2(cx, cy, ax, ay, bx, by) < c2:
                return False
            if _point_segment_dist2(dx, dy, ax, ay, bx, by) < c2:
                return False
            if _point_segment_dist2(ax, ay, cx, cy, dx, dy) < c2:
                return False
            if _point_segment_dist2(bx, by, cx, cy, dx, dy) < c2:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def _tangent(wx: float, wy: float, din: np.ndarray, dout: np.ndarray, i: int) -> bool:
    # The boundary neighbours of node i lie at -din and +dout; the line is tangent when both are on one side.
    s_prev = -(wx * din[i, 1] - wy * din[i, 0])
    s_next = wx * dout[i, 1] - wy * dout[i, 0]
    return s_prev * s_next >= -1e-12


@numba.njit(cache=True, nogil=True)
def astar(
    nodes: np.ndarray,
    din: np.ndarray,
    dout: np.ndarray,
    is_corner: np.ndarray,
    node_clear: np.ndarray,
    start: int,
    goal: int,
    edge_a: np.ndarray,
    edge_b: np.ndarray,
    poly_start: np.ndarray,
    poly_box: np.ndarray,
) -> tuple[np.ndarray, int]:
    """Lazy A* over the reduced visibility graph; returns (parent array, number of edge tests)."""
    n = nodes.shape[0]
    g = np.full(n, np.inf)
    h = np.empty(n)
    for i in range(n):
        h[i] = math.hypot(nodes[i, 0] - nodes[goal, 0], nodes[i, 1] - nodes[goal, 1])
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    g[start] = 0.0
    tests = 0
    while True:
        u = -1
        best = np.inf
        for i in range(n):
            if not closed[i] and g[i] + h[i] < best:
                best = g[i] + h[i]
                u = i
        if u == -1 or u == goal:
            break
        closed[u] = True
        ux, uy = nodes[u, 0], nodes[u, 1]
        for v in range(n):
            if closed[v]:
                continue
            wx, wy = nodes[v, 0] - ux, nodes[v, 1] - uy
            d = math.hypot(wx, wy)
            if g[u] + d >= g[v]:
                continue
            if is_corner[u] and not _tangent(wx, wy, din, dout, u):
                continue
            if is_corner[v] and not _tangent(wx, wy, din, dout, v):
                continue
            tests += 1
            c = min(node_clear[u], node_clear[v])
            if segment_clear(ux, uy, nodes[v, 0], nodes[v, 1], c, edge_a, edge_b, poly_start, poly_box):
                g[v] = g[u] + d
                parent[v] = u
    return parent, tests


@numba.njit(cache=True, nogil=True)
def capped_clearances(
    points: np.ndarray,
    cap: float,
    edge_a: np.ndarray,
    edge_b: np.ndarray,
    poly_start: np.ndarray,
    poly_box: np.ndarray,
) -> np.ndarray:
    """min(distance to the nearest obstacle edge, cap) for each point; polygons beyond ``cap`` are skipped."""
    n = points.shape[0]
    out = np.full(n, cap)
    for i in range(n):
        px, py = points[i, 0], points[i, 1]
        best = cap * cap
        for p in range(poly_box.shape[0]):
            bx = max(poly_box[p, 0] - px, 0.0, px - poly_box[p, 2])
            by = max(poly_box[p, 1] - py, 0.0, py - poly_box[p, 3])
            if bx * bx + by * by >= best:
                continue
            for e in range(poly_start[p], poly_start[p + 1]):
                d2 = _point_segment_dist2(px, py, edge_a[e, 0], edge_a[e, 1], edge_b[e, 0], edge_b[e, 1])
                if d2 < best:
                    best = d2
        out[i] = math.sqrt(best)
    return out


@numba.njit(cache=True, nogil=True)
def corner_nodes_kernel(
    verts: np.ndarray, poly_start: np.ndarray, clearance: float, margin: float, max_arc_step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Graph nodes around convex corners of CCW polygons (see ``planner.corner_nodes``)."""
    n_poly = poly_start.shape[0] - 1
    cap = 0
    for p in range(n_poly):
        cap += 4 * (poly_start[p + 1] - poly_start[p])
    nodes = np.empty((cap, 2))
    din = np.empty((cap, 2))
    dout = np.empty((cap, 2))
    r0 = clearance * (1.0 + margin)
    k_out = 0
    for p in range(n_poly):
        s, e = poly_start[p], poly_start[p + 1]
        n = e - s
        for i in range(n):
            ax, ay = verts[s + (i - 1) % n, 0], verts[s + (i - 1) % n, 1]
            vx, vy = verts[s + i, 0], verts[s + i, 1]
            bx, by = verts[s + (i + 1) % n, 0], verts[s + (i + 1) % n, 1]
            e1x, e1y = vx - ax, vy - ay
            e2x, e2y = bx - vx, by - vy
            n1 = math.hypot(e1x, e1y)
            n2 = math.hypot(e2x, e2y)
            if n1 <= 1e-12 or n2 <= 1e-12:
                continue
            e1x, e1y, e2x, e2y = e1x / n1, e1y / n1, e2x / n2, e2y / n2
            cross = e1x * e2y - e1y * e2x
            if cross <= 1e-9:
                continue
            a1 = math.atan2(-e1x, e1y)
            phi = math.atan2(cross, e1x * e2x + e1y * e2y)
            k = max(1, int(math.ceil(phi / max_arc_step - 1e-9)))  # noqa: RUF046 - explicit for numba
            r = r0 / math.cos(phi / (2 * k))
            for j in range(k):
                theta = a1 + phi * (2 * j + 1) / (2 * k)
                nodes[k_out, 0] = vx + r * math.cos(theta)
                nodes[k_out, 1] = vy + r * math.sin(theta)
                t_in = a1 + phi * j / k
                t_out = a1 + phi * (j + 1) / k
                din[k_out, 0], din[k_out, 1] = -math.sin(t_in), math.cos(t_in)
                dout[k_out, 0], dout[k_out, 1] = -math.sin(t_out), math.cos(t_out)
                k_out += 1
    return nodes[:k_out].copy(), din[:k_out].copy(), dout[:k_out].copy()


@numba.njit(cache=True, nogil=True)
def signed_distances(
    points: np.ndarray,
    width: float,
    height: float,
    edge_a: np.ndarray,
    edge_b: np.ndarray,
    poly_start: np.ndarray,
    poly_box: np.ndarray,
    walls: bool,
    cap: float = np.inf,
) -> np.ndarray:  # pragma: no cover - compiled
    """Signed distance of each point to the polygons and (if ``walls``) the arena border (negative inside them),
    capped at ``cap``: polygons further than the cap are not looked at."""
    n = points.shape[0]
    out = np.empty(n)
    for i in range(n):
        px, py = points[i, 0], points[i, 1]
        best = min(min(px, py, width - px, height - py) if walls else np.inf, cap)
        if best <= 0.0:
            out[i] = best
            continue
        sign = 1.0
        for p in range(poly_box.shape[0]):
            bx = max(poly_box[p, 0] - px, 0.0, px - poly_box[p, 2])
            by = max(poly_box[p, 1] - py, 0.0, py - poly_box[p, 3])
            if bx * bx + by * by >= best * best:
                continue
            d2 = np.inf
            inside = False
            for e in range(poly_start[p], poly_start[p + 1]):
                ax, ay = edge_a[e, 0], edge_a[e, 1]
                cx, cy = edge_b[e, 0], edge_b[e, 1]
                d2 = min(d2, _point_segment_dist2(px, py, ax, ay, cx, cy))
                if (ay > py) != (cy > py) and px < (cx - ax) * (py - ay) / (cy - ay) + ax:
                    inside = not inside
            if inside:
                best, sign = math.sqrt(d2), -1.0
                break
            best = min(best, math.sqrt(d2))
        out[i] = sign * best
    return out
