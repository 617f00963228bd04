"""Planar polygon geometry shared by maps, the planner and the physics.

Polygons are ``(k, 2)`` float64 arrays of vertices without the closing vertex repeated. All functions are pure
and deterministic.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_EPS = 1e-12


def signed_area(poly: FloatArray) -> float:
    """Shoelace area: positive for counter-clockwise vertex order."""
    x, y = poly[:, 0], poly[:, 1]
    # np.roll(v, -1) without its overhead: the same values in a new contiguous array, so the same dot products.
    return 0.5 * float(np.dot(x, np.concatenate((y[1:], y[:1]))) - np.dot(np.concatenate((x[1:], x[:1])), y))


def ensure_ccw(poly: FloatArray) -> FloatArray:
    """Return ``poly`` in counter-clockwise order (a copy)."""
    return poly.copy() if signed_area(poly) > 0 else poly[::-1].copy()


def remove_duplicate_vertices(poly: FloatArray, tol: float = 1e-9) -> FloatArray:
    """Drop consecutive duplicate vertices (including a repeated closing vertex)."""
    # np.roll(poly, 1, axis=0) without its overhead (the same values, so the same norms).
    keep = np.linalg.norm(poly - np.concatenate((poly[-1:], poly[:-1])), axis=1) > tol
    return poly[keep]


def clean_polygon(poly: FloatArray, tol: float = 1e-9) -> FloatArray:
    """Drop duplicate and collinear vertices (e.g. after clipping a polygon to the arena)."""
    p = remove_duplicate_vertices(poly, tol)
    changed = True
    while changed and len(p) >= 3:
        changed = False
        prev, nxt = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
        cross = (p[:, 0] - prev[:, 0]) * (nxt[:, 1] - p[:, 1]) - (p[:, 1] - prev[:, 1]) * (nxt[:, 0] - p[:, 0])
        flat = np.abs(cross) <= tol * (1.0 + np.abs(p).max())
        if flat.any():
            p = p[~flat] if (~flat).sum() >= 3 else p[:0]
            changed = True
    return p


def _orient(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _on_segment(a: FloatArray, b: FloatArray, p: FloatArray) -> bool:
    return bool(
        min(a[0], b[0]) - 1e-12 <= p[0] <= max(a[0], b[0]) + 1e-12
        and min(a[1], b[1]) - 1e-12 <= p[1] <= max(a[1], b[1]) + 1e-12
    )


def segments_intersect(p1: FloatArray, p2: FloatArray, q1: FloatArray, q2: FloatArray) -> bool:
    """True if closed segments p1p2 and q1q2 share at least one point."""
    d1, d2 = _orient(q1, q2, p1), _orient(q1, q2, p2)
    d3, d4 = _orient(p1, p2, q1), _orient(p1, p2, q2)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        return True
    return bool(
        (abs(d1) <= _EPS and _on_segment(q1, q2, p1))
        or (abs(d2) <= _EPS and _on_segment(q1, q2, p2))
        or (abs(d3) <= _EPS and _on_segment(p1, p2, q1))
        or (abs(d4) <= _EPS and _on_segment(p1, p2, q2))
    )


def find_self_intersection(poly: FloatArray) -> tuple[int, int] | None:
    """Return the indices ``(i, j)`` of two non-adjacent edges that intersect, or None if ``poly`` is simple.

    Edge ``i`` joins vertex ``i`` and ``i + 1``. Adjacent edges may only share their common vertex; a zero-area
    spike (an edge folding back onto its neighbour) counts as a self-intersection. The pair returned is the first
    in ``(i, j)`` order, as :func:`segments_intersect` decides each pair; edge ``i`` is tested against all later
    edges at once (the pairwise loop took 3 s for 1,000 vertices and minutes for 10,000, found by the map fuzzer).
    """
    n = len(poly)
    p = np.asarray(poly, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    # Edge bounding boxes, widened by more than the tests' tolerance: pairs whose boxes are apart cannot touch.
    lo, hi = np.minimum(p, q) - 1e-9, np.maximum(p, q) + 1e-9
    for i in range(n):
        a, b = p[i], q[i]
        if i + 1 < n and _adjacent_overlap(a, p[(i + 2) % n], shared=b):
            return (i, i + 1)
        stop = n - 1 if i == 0 else n  # edge n - 1 is adjacent to edge 0 (tested last, as j = n - 1)
        if i + 2 < stop:
            sl = slice(i + 2, stop)
            near = np.flatnonzero(
                (lo[sl, 0] <= hi[i, 0]) & (hi[sl, 0] >= lo[i, 0]) & (lo[sl, 1] <= hi[i, 1]) & (hi[sl, 1] >= lo[i, 1])
            )
            if len(near):
                hits = _segments_intersect_many(a, b, p[i + 2 + near], q[i + 2 + near])
                if hits.any():
                    return (i, i + 2 + int(near[np.argmax(hits)]))
        if i == 0 and n - 1 > 1 and _adjacent_overlap(b, p[n - 1], shared=a):
            return (0, n - 1)
    return None


def _adjacent_overlap(other_i: FloatArray, other_j: FloatArray, *, shared: FloatArray) -> bool:
    """Whether two edges meeting at ``shared`` fold onto each other (their far ends ``other_i`` and ``other_j``
    lie on the same ray from it)."""
    u, v = other_i - shared, other_j - shared
    cross = u[0] * v[1] - u[1] * v[0]
    return bool(abs(cross) <= 1e-12 * (np.linalg.norm(u) * np.linalg.norm(v) + _EPS) and np.dot(u, v) > 0)


def _segments_intersect_many(p1: FloatArray, p2: FloatArray, q1: FloatArray, q2: FloatArray) -> NDArray[np.bool_]:
    """:func:`segments_intersect` of segment p1p2 with each segment ``q1[k] q2[k]`` (the same arithmetic)."""
    c0, c1, d0, d1_ = q1[:, 0], q1[:, 1], q2[:, 0], q2[:, 1]
    a0, a1, b0, b1 = float(p1[0]), float(p1[1]), float(p2[0]), float(p2[1])
    o1 = (d0 - c0) * (a1 - c1) - (d1_ - c1) * (a0 - c0)  # _orient(q1, q2, p1)
    o2 = (d0 - c0) * (b1 - c1) - (d1_ - c1) * (b0 - c0)  # _orient(q1, q2, p2)
    o3 = (b0 - a0) * (c1 - a1) - (b1 - a1) * (c0 - a0)  # _orient(p1, p2, q1)
    o4 = (b0 - a0) * (d1_ - a1) - (b1 - a1) * (d0 - a0)  # _orient(p1, p2, q2)
    proper = (((o1 > 0) & (o2 < 0)) | ((o1 < 0) & (o2 > 0))) & (((o3 > 0) & (o4 < 0)) | ((o3 < 0) & (o4 > 0)))
    lo0, hi0 = np.minimum(c0, d0) - 1e-12, np.maximum(c0, d0) + 1e-12
    lo1, hi1 = np.minimum(c1, d1_) - 1e-12, np.maximum(c1, d1_) + 1e-12
    on_q_a = (lo0 <= a0) & (a0 <= hi0) & (lo1 <= a1) & (a1 <= hi1)
    on_q_b = (lo0 <= b0) & (b0 <= hi0) & (lo1 <= b1) & (b1 <= hi1)
    plo0, phi0 = min(a0, b0) - 1e-12, max(a0, b0) + 1e-12
    plo1, phi1 = min(a1, b1) - 1e-12, max(a1, b1) + 1e-12
    on_p_c = (plo0 <= c0) & (c0 <= phi0) & (plo1 <= c1) & (c1 <= phi1)
    on_p_d = (plo0 <= d0) & (d0 <= phi0) & (plo1 <= d1_) & (d1_ <= phi1)
    touch = (
        ((np.abs(o1) <= _EPS) & on_q_a)
        | ((np.abs(o2) <= _EPS) & on_q_b)
        | ((np.abs(o3) <= _EPS) & on_p_c)
        | ((np.abs(o4) <= _EPS) & on_p_d)
    )
    return np.asarray(proper | touch)


def points_in_polygon(points: FloatArray, poly: FloatArray) -> NDArray[np.bool_]:
    """Even-odd rule point-in-polygon test for many points (points on the boundary may go either way)."""
    pts = np.atleast_2d(points)
    x, y = pts[:, 0][:, None], pts[:, 1][:, None]
    x1, y1 = poly[:, 0][None, :], poly[:, 1][None, :]
    x2, y2 = np.roll(poly[:, 0], -1)[None, :], np.roll(poly[:, 1], -1)[None, :]
    cond = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    crossings = np.sum(cond & (x < xint), axis=1)
    return np.asarray(crossings % 2 == 1)


def point_polygon_distance(points: FloatArray, poly: FloatArray) -> FloatArray:
    """Distance from each point to the boundary of ``poly``."""
    pts = np.atleast_2d(points)
    a = poly[None, :, :]
    b = np.roll(poly, -1, axis=0)[None, :, :]
    ab = b - a
    ap = pts[:, None, :] - a
    t = np.clip(np.sum(ap * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), _EPS), 0.0, 1.0)
    closest = a + t[..., None] * ab
    d = np.linalg.norm(pts[:, None, :] - closest, axis=2)
    return np.asarray(d.min(axis=1))


def triangulate(poly: FloatArray) -> list[FloatArray]:
    """Ear-clipping triangulation of a simple polygon (any vertex order) into CCW triangles."""
    p = ensure_ccw(remove_duplicate_vertices(poly))
    idx = list(range(len(p)))
    tris: list[FloatArray] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(p) ** 2:
        guard += 1
        n = len(idx)
        ear_found = False
        for k in range(n):
            i0, i1, i2 = idx[(k - 1) % n], idx[k], idx[(k + 1) % n]
            a, b, c = p[i0], p[i1], p[i2]
            if _orient(a, b, c) <= 1e-12:
                continue  # reflex or degenerate corner
            others = [p[j] for j in idx if j not in (i0, i1, i2)]
            if others:
                o = np.array(others)
                inside = _points_in_triangle(o, a, b, c)
                if np.any(inside):
                    continue
            tris.append(np.array([a, b, c]))
            del idx[k]
            ear_found = True
            break
        if not ear_found:
            # Collinear leftovers: drop the flattest vertex and continue.
            areas = [abs(_orient(p[idx[(k - 1) % n]], p[idx[k]], p[idx[(k + 1) % n]])) for k in range(n)]
            del idx[int(np.argmin(areas))]
    if len(idx) == 3 and abs(_orient(p[idx[0]], p[idx[1]], p[idx[2]])) > 1e-12:
        tris.append(np.array([p[idx[0]], p[idx[1]], p[idx[2]]]))
    return tris


def _points_in_triangle(pts: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray) -> NDArray[np.bool_]:
    def side(p1: FloatArray, p2: FloatArray) -> FloatArray:
        return np.asarray((p2[0] - p1[0]) * (pts[:, 1] - p1[1]) - (p2[1] - p1[1]) * (pts[:, 0] - p1[0]))

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    return np.asarray((s1 >= -1e-12) & (s2 >= -1e-12) & (s3 >= -1e-12))


def is_convex(poly: FloatArray) -> bool:
    """True if the CCW polygon ``poly`` is convex (collinear vertices allowed)."""
    n = len(poly)
    return all(_orient(poly[i - 1], poly[i], poly[(i + 1) % n]) >= -1e-9 for i in range(n))


def convex_decompose(poly: FloatArray) -> list[FloatArray]:
    """Split a simple polygon into convex CCW pieces (ear clipping, then Hertel–Mehlhorn merging).

    The pieces tile the polygon exactly; a convex input comes back as itself.
    """
    p = ensure_ccw(remove_duplicate_vertices(poly))
    if _is_convex_idx(p, np.arange(len(p)), len(p)):  # is_convex(p), compiled
        return [p]
    # The same steps compiled (triangulate's own normalisation of p first, as it makes it).
    verts, starts, decided = convex_pieces_kernel(np.ascontiguousarray(ensure_ccw(remove_duplicate_vertices(p))))
    if decided:
        return [verts[starts[k] : starts[k + 1]].copy() for k in range(len(starts) - 1)]
    return _convex_decompose_py(p)


def _convex_decompose_py(p: FloatArray) -> list[FloatArray]:
    """:func:`convex_decompose` of the CCW, non-convex ``p`` in Python (numpy's dot products sign the areas)."""
    pieces = [[tuple(v) for v in t] for t in triangulate(p)]
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                candidate = _merge_if_convex(pieces[i], pieces[j])
                if candidate is not None:
                    pieces[i] = candidate
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return [np.array(pc, dtype=np.float64) for pc in pieces]


def _merge_if_convex(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> list[tuple[float, float]] | None:
    na, nb = len(a), len(b)
    for i in range(na):
        u, v = a[i], a[(i + 1) % na]
        for j in range(nb):
            if b[j] == v and b[(j + 1) % nb] == u:
                # Shared edge u->v in a, v->u in b: splice b's other vertices between u and v.
                rest = [b[(j + 2 + k) % nb] for k in range(nb - 2)]
                merged = [*a[: i + 1], *rest, *a[i + 1 :]]
                arr = np.array(merged)
                if is_convex(arr) and signed_area(arr) > 0:
                    return merged
                return None
    return None


def polygon_edges(polys: list[FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Stack the edges of ``polys`` into start points ``(E, 2)`` and end points ``(E, 2)``."""
    if not polys:
        return np.zeros((0, 2)), np.zeros((0, 2))
    a = np.concatenate(polys, axis=0)
    b = np.concatenate([np.roll(p, -1, axis=0) for p in polys], axis=0)
    return a, b


# ------------------------------------------------------------------------------------ compiled decomposition
@numba.njit(cache=True, nogil=True)
def _orient_xy(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@numba.njit(cache=True, nogil=True)
def _is_convex_idx(p: np.ndarray, idx: np.ndarray, n: int) -> bool:
    for i in range(n):
        a, b, c = idx[(i - 1) % n], idx[i], idx[(i + 1) % n]
        if _orient_xy(p[a, 0], p[a, 1], p[b, 0], p[b, 1], p[c, 0], p[c, 1]) < -1e-9:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _ear_clip(p: np.ndarray) -> tuple[np.ndarray, int]:
    """:func:`triangulate`'s ear clipping of the CCW polygon ``p``: ``(triangles as vertex indices, count)``."""
    n = p.shape[0]
    idx = np.arange(n)
    m = n
    tris = np.empty((max(n - 2, 1), 3), dtype=np.int64)
    nt = 0
    guard = 0
    while m > 3 and guard < 10 * n * n:
        guard += 1
        ear = -1
        for k in range(m):
            i0, i1, i2 = idx[(k - 1) % m], idx[k], idx[(k + 1) % m]
            ax, ay, bx, by, cx, cy = p[i0, 0], p[i0, 1], p[i1, 0], p[i1, 1], p[i2, 0], p[i2, 1]
            if _orient_xy(ax, ay, bx, by, cx, cy) <= 1e-12:
                continue
            inside = False
            for q in range(m):
                j = idx[q]
                if j in (i0, i1, i2):
                    continue
                px, py = p[j, 0], p[j, 1]
                s1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                s2 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
                s3 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
                if s1 >= -1e-12 and s2 >= -1e-12 and s3 >= -1e-12:
                    inside = True
                    break
            if not inside:
                tris[nt, 0], tris[nt, 1], tris[nt, 2] = i0, i1, i2
                nt += 1
                ear = k
                break
        if ear < 0:  # collinear leftovers: drop the flattest vertex
            best = np.inf
            for k in range(m):
                a, b, c = idx[(k - 1) % m], idx[k], idx[(k + 1) % m]
                area = abs(_orient_xy(p[a, 0], p[a, 1], p[b, 0], p[b, 1], p[c, 0], p[c, 1]))
                if area < best:
                    best = area
                    ear = k
        for q in range(ear, m - 1):
            idx[q] = idx[q + 1]
        m -= 1
    if m == 3:
        a, b, c = idx[0], idx[1], idx[2]
        if abs(_orient_xy(p[a, 0], p[a, 1], p[b, 0], p[b, 1], p[c, 0], p[c, 1])) > 1e-12:
            tris[nt, 0], tris[nt, 1], tris[nt, 2] = a, b, c
            nt += 1
    return tris, nt


@numba.njit(cache=True, nogil=True)
def _same(p: np.ndarray, i: int, j: int) -> bool:
    return p[i, 0] == p[j, 0] and p[i, 1] == p[j, 1]


@numba.njit(cache=True, nogil=True)
def _try_merge(p: np.ndarray, pieces: np.ndarray, lens: np.ndarray, i: int, j: int, out: np.ndarray) -> int:
    """``_merge_if_convex`` of pieces i and j into ``out``: its length, 0 for no merge, -1 for an area too close
    to zero to sign here."""
    na, nb = lens[i], lens[j]
    for s in range(na):
        u, v = pieces[i, s], pieces[i, (s + 1) % na]
        for t in range(nb):
            if _same(p, pieces[j, t], v) and _same(p, pieces[j, (t + 1) % nb], u):
                k = 0
                for q in range(s + 1):
                    out[k] = pieces[i, q]
                    k += 1
                for q in range(nb - 2):
                    out[k] = pieces[j, (t + 2 + q) % nb]
                    k += 1
                for q in range(s + 1, na):
                    out[k] = pieces[i, q]
                    k += 1
                if not _is_convex_idx(p, out, k):
                    return 0
                area, scale = 0.0, 0.0
                for q in range(k):
                    a, b = out[q], out[(q + 1) % k]
                    area += p[a, 0] * p[b, 1] - p[b, 0] * p[a, 1]
                    scale += abs(p[a, 0] * p[b, 1]) + abs(p[b, 0] * p[a, 1])
                if abs(area) <= 1e-10 * scale:
                    return -1
                return k if area > 0 else 0
    return 0


@numba.njit(cache=True, nogil=True)
def convex_pieces_kernel(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """:func:`convex_decompose`'s ear clipping and merging of the CCW, non-convex polygon ``p`` (no repeated
    vertices): ``(piece vertices, piece starts, decided)``; not decided when a merged piece's area is too close
    to zero to sign without numpy's own dot products."""
    n = p.shape[0]
    tris, nt = _ear_clip(p)
    pieces = np.zeros((max(nt, 1), n), dtype=np.int64)
    lens = np.zeros(max(nt, 1), dtype=np.int64)
    for k in range(nt):
        pieces[k, 0], pieces[k, 1], pieces[k, 2] = tris[k, 0], tris[k, 1], tris[k, 2]
        lens[k] = 3
    count = nt
    out = np.empty(n * 2, dtype=np.int64)
    merged = True
    while merged:
        merged = False
        for i in range(count):
            for j in range(i + 1, count):
                k = _try_merge(p, pieces, lens, i, j, out)
                if k < 0:
                    return np.zeros((0, 2)), np.zeros(1, dtype=np.int64), False
                if k > 0:
                    pieces[i, :k] = out[:k]
                    lens[i] = k
                    for q in range(j, count - 1):
                        pieces[q] = pieces[q + 1]
                        lens[q] = lens[q + 1]
                    count -= 1
                    merged = True
                    break
            if merged:
                break
    starts = np.zeros(count + 1, dtype=np.int64)
    for k in range(count):
        starts[k + 1] = starts[k] + lens[k]
    verts = np.empty((starts[count], 2))
    for k in range(count):
        for q in range(lens[k]):
            verts[starts[k] + q, 0] = p[pieces[k, q], 0]
            verts[starts[k] + q, 1] = p[pieces[k, q], 1]
    return verts, starts, True
