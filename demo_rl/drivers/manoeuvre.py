"""Manoeuvres for tight spots: a small hybrid-A* search over forward and reverse arcs of the kinematic car.

When the car cannot simply follow its line (the nose is blocked, the target is behind it and a forward turn does
not fit, or it is stuck), :func:`search` looks for a short sequence of constant-steering arcs, forwards and
backwards (a three-point turn, backing out of a dead end, threading an S-bend), that brings the car onto the line
some metres ahead with the line's heading. Every arc is checked by sweeping the body outline against the
:class:`~demo_rl.drivers.field.DistanceField`. The search is A* over a grid of positions and headings; costs are
metres driven, with reversing and changes of direction costing extra.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np

from demo_rl.drivers.field import DistanceField
from demo_rl.geometry import FloatArray
from demo_rl.vehicles import CarSpec

STEERS = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
"""Steering commands of the arcs."""


def arc_poses(
    spec: CarSpec, x: float, y: float, h: float, steers: FloatArray, dists: FloatArray, fractions: FloatArray
) -> FloatArray:
    """Centre poses ``(m, k, 3)`` along ``m`` kinematic-bicycle arcs at ``k`` fractions of their length.

    Args:
        spec: the car (wheelbase and steering range).
        x, y, h: the start pose of the body centre (m, rad).
        steers: ``(m,)`` steering commands in [-1, 1] (positive turns right).
        dists: ``(m,)`` signed arc lengths (m, negative backwards), measured at the rear axle.
        fractions: ``(k,)`` fractions in (0, 1] of each arc to sample.
    """
    kappa = np.tan(-np.asarray(steers) * spec.max_steer) / spec.wheelbase
    s = np.asarray(dists)[:, None] * np.asarray(fractions)[None, :]
    heads = h + kappa[:, None] * s
    half = 0.5 * spec.wheelbase
    rx0, ry0 = x - half * math.cos(h), y - half * math.sin(h)
    straight = np.abs(kappa) < 1e-9
    k_safe = np.where(straight, 1.0, kappa)[:, None]
    rx = np.where(straight[:, None], rx0 + s * math.cos(h), rx0 + (np.sin(heads) - math.sin(h)) / k_safe)
    ry = np.where(straight[:, None], ry0 + s * math.sin(h), ry0 - (np.cos(heads) - math.cos(h)) / k_safe)
    return np.stack([rx + half * np.cos(heads), ry + half * np.sin(heads), heads], axis=-1)


def body_outline(length: float, width: float, spacing: float) -> FloatArray:
    """Points (body frame, centre at the origin, x forward) along the car's rectangle, at most ``spacing`` apart."""
    hl, hw = length / 2.0, width / 2.0
    corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, hw]])
    pts = []
    for a, b in itertools.pairwise(corners):
        k = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing))
        pts.append(a + (b - a) * (np.arange(k)[:, None] / k))
    return np.concatenate(pts, axis=0)


def outline_clearance(field: DistanceField, outline: FloatArray, poses: FloatArray) -> FloatArray:
    """Least clearance (m) of the body outline (body-frame points) at each pose of ``poses`` (``(..., 3)``)."""
    c, s = np.cos(poses[..., 2])[..., None], np.sin(poses[..., 2])[..., None]
    px = poses[..., 0:1] + outline[:, 0] * c - outline[:, 1] * s
    py = poses[..., 1:2] + outline[:, 0] * s + outline[:, 1] * c
    d = field.distance(np.stack([px.ravel(), py.ravel()], axis=1)).reshape(px.shape)
    return np.asarray(np.min(d, axis=-1))


@dataclass(frozen=True)
class Manoeuvre:
    """A sequence of arcs.

    Attributes:
        poses: ``(n, 3)`` centre pose at the end of each arc.
        steer: ``(n,)`` steering command of each arc.
        direction: ``(n,)`` +1 forwards, -1 backwards.
    """

    poses: FloatArray
    steer: FloatArray
    direction: FloatArray


@dataclass(frozen=True)
class SearchConfig:
    """Settings of :func:`search`."""

    step: float = 0.8
    """Arc length of one expansion (m)."""
    cell: float = 0.4
    """Position grid of the closed set (m)."""
    heading_bins: int = 48
    """Heading grid of the closed set (bins per turn)."""
    margin: float = 0.25
    """Least clearance (m) of the swept outline."""
    escape_distance: float = 1.6
    """Starting closer than ``margin``, the arcs within this cost (m) of the start may keep less."""
    reverse_cost: float = 1.5
    """Cost per metre backwards, relative to forwards."""
    switch_cost: float = 2.0
    """Cost of a change of direction (m equivalent)."""
    position_tolerance: float = 1.0
    """How close (m) to the goal point counts."""
    heading_tolerance: float = math.radians(25)
    """How close to the goal heading counts (rad)."""
    heuristic_weight: float = 1.5
    """Weighted A*: the estimate of the remaining cost times this."""
    turn_weight: float = 1.0
    """The estimate adds the heading still to turn times the turning radius times this."""
    max_expansions: int = 2500
    """Give up after this many expansions."""


def search(
    field: DistanceField,
    outline: FloatArray,
    spec: CarSpec,
    start: tuple[float, float, float],
    goal: FloatArray,
    goal_heading: float,
    config: SearchConfig | None = None,
) -> Manoeuvre | None:
    """The cheapest arc sequence from ``start`` (x, y, heading) to ``goal`` with ``goal_heading``, or None."""
    cfg = config or SearchConfig()
    frac = np.array([0.25, 0.5, 0.75, 1.0])
    radius = spec.wheelbase / math.tan(spec.max_steer)
    gx, gy = float(goal[0]), float(goal[1])

    def estimate(x: float, y: float, h: float) -> float:
        turn = abs((h - goal_heading + math.pi) % (2 * math.pi) - math.pi)
        return cfg.heuristic_weight * (math.hypot(gx - x, gy - y) + cfg.turn_weight * radius * turn)

    steers = np.concatenate([STEERS, STEERS])
    dirs = np.concatenate([np.ones(len(STEERS)), -np.ones(len(STEERS))])
    here = float(outline_clearance(field, outline, np.array([start]))[0])
    # Starting closer than the margin (it is usually why we are here), the first arcs may keep less.
    relaxed = max(0.01, min(cfg.margin, here - 0.01))

    def key(x: float, y: float, h: float) -> tuple[int, int, int]:
        b = round(h / (2 * math.pi) * cfg.heading_bins) % cfg.heading_bins
        return math.floor(x / cfg.cell), math.floor(y / cfg.cell), b

    poses = [start]
    parent = [-1]
    steer_of = [0.0]
    dir_of = [0.0]
    cost = [0.0]
    heap = [(estimate(*start), 0)]
    closed: set[tuple[int, int, int]] = set()
    expansions = 0
    while heap and expansions < cfg.max_expansions:
        _, i = heapq.heappop(heap)
        x, y, h = poses[i]
        k = key(x, y, h)
        if k in closed:
            continue
        closed.add(k)
        if (
            math.hypot(gx - x, gy - y) <= cfg.position_tolerance
            and abs((h - goal_heading + math.pi) % (2 * math.pi) - math.pi) <= cfg.heading_tolerance
        ):
            return _unwind(i, poses, parent, steer_of, dir_of)
        expansions += 1
        ends = arc_poses(spec, x, y, h, steers, dirs * cfg.step, frac)
        clear = np.min(outline_clearance(field, outline, ends), axis=1)
        margin = relaxed if cost[i] < cfg.escape_distance else cfg.margin
        for j in np.nonzero(clear >= margin)[0]:
            ex, ey, eh = (float(v) for v in ends[j, -1])
            if key(ex, ey, eh) in closed:
                continue
            g = cost[i] + cfg.step * (1.0 if dirs[j] > 0 else cfg.reverse_cost)
            if dir_of[i] != 0.0 and dir_of[i] != dirs[j]:
                g += cfg.switch_cost
            g += 0.2 * abs(steers[j] - steer_of[i])
            poses.append((ex, ey, eh))
            parent.append(i)
            steer_of.append(float(steers[j]))
            dir_of.append(float(dirs[j]))
            cost.append(g)
            heapq.heappush(heap, (g + estimate(ex, ey, eh), len(poses) - 1))
    return None


def _unwind(
    i: int, poses: list[tuple[float, float, float]], parent: list[int], steer_of: list[float], dir_of: list[float]
) -> Manoeuvre:
    chain = []
    while parent[i] >= 0:
        chain.append(i)
        i = parent[i]
    chain.reverse()
    return Manoeuvre(
        poses=np.array([poses[j] for j in chain]).reshape(-1, 3),
        steer=np.array([steer_of[j] for j in chain]),
        direction=np.array([dir_of[j] for j in chain]),
    )
