"""The turnaround bound: a lower bound on the completion time from the walls a route must double back around.

**Chords.** Take an obstacle ``P`` that touches the arena border, say the bottom one (the others are the same
after a rotation), and a vertical line ``x = c`` whose intersection with ``P`` is a segment from the border up
to a tip ``(c, y_tip)``. The line cuts the arena in two; if the start and the whole goal disc lie on opposite
sides, every route crosses the line. It cannot cross inside ``P``, nor closer than the vehicle's clearance ``r``
to the tip (a point of ``P``), so at the crossing ``y ≥ y_tip + r`` (``y ≤ y_tip − r`` for a wall hanging from
the top). Such a line is a *chord* with the window ``[y_tip + r, ∞)``.

**Chains.** Take all the vertical chords between the start and the goal. The first time ``x(t)`` reaches each
chord's ``c`` comes in the order of ``|c − x_start|`` (first hitting times of increasing levels), and at that
time ``y`` lies in the chord's window. So ``y(t)`` visits the windows in that order, starts at ``y_start`` at
rest, and ends within the goal radius (``|y − y_goal| ≤ R``). The lazy 1-D path that moves only when a window
forces it (:func:`forced_legs`) has alternating extremes ``e_1, e_2, …``; any ``y(t)`` that visits the windows
in order has its own extremes at least as far out, in the same order, each an interior maximum or minimum (so
``ẏ = 0`` there). The time is therefore at least the sum of rest-to-rest 1-D minimum times over the legs
``|e_k − e_{k+1}|`` plus a from-rest time for the last leg. Horizontal chords give a chain on ``x``.

**1-D dynamics.** Without contact the drone's axial motion is exactly ``ÿ = u_y − k·ẏ`` with ``|u_y| ≤ a``
(``|u| ≤ a``): its minimum times are bang-bang with one switch (:func:`drone_rest_to_rest`). A contact can
redirect velocity (it removes the normal component), so the chain needs a branch per leg ``j`` in which the first
crash happens: the legs before are contact-free (rest-to-rest times); the drone's speed obeys
``d|v|/dt ≤ a − k|v|`` and contacts never add speed, so up to the crash it is below ``(a/k)(1 − e^{−kt})`` and
after it, with at most ``a/2``, below ``a/2k + (s_c − a/2k)e^{−k(t − t_c)}``; the rest of the chain's travel
takes at least what those envelopes allow (:func:`drone_envelope_time`), wherever in leg ``j`` the crash comes.
The bound is the least of the contact-free chain and all crash branches; the crash branches use windows computed
with ``r`` less the penetration a contact allows.

The car's contacts cost it nothing in its dynamics (only reward), so its crash branch at the first leg covers
the chain's travel at top speed: that never beats the path bound, and the car's bound is its path bound. The
contact-free car chain (:func:`car_accel_limit`: the largest acceleration its brakes, drag and tyres can give in
any direction) is kept for reports.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.vehicles import CarSpec, DroneSpec

if TYPE_CHECKING:
    from demo_rl.maps.model import MazeMap

GRAVITY = 9.81
"""m/s² (as in the physics)."""
_TOUCH = 1e-6
"""An obstacle within this of the border (m) touches it."""
_SAMPLES = 12
"""Chord positions tried per obstacle and border side."""


@dataclass(frozen=True)
class Chord:
    """A line across the arena that every route crosses in a window.

    Attributes:
        axis: 0 for a vertical line ``x = level`` (the window is on ``y``), 1 for a horizontal one.
        level: the line's coordinate (m).
        lo: the window's lower end (m, ``-inf`` if open).
        hi: the window's upper end (m, ``inf`` if open).
    """

    axis: int
    level: float
    lo: float
    hi: float


def _crossings(poly: FloatArray, axis: int, c: float) -> list[float]:
    """Sorted coordinates (along the other axis) where the line ``coord[axis] = c`` crosses ``poly``'s edges."""
    a, b = poly, np.roll(poly, -1, axis=0)
    other = 1 - axis
    out = []
    for p, q in zip(a, b, strict=True):
        if (p[axis] - c) * (q[axis] - c) < 0.0:
            t = (c - p[axis]) / (q[axis] - p[axis])
            out.append(float(p[other] + t * (q[other] - p[other])))
    return sorted(out)


def find_chords(m: MazeMap, clearance: float) -> list[Chord]:
    """The chords of ``m`` for a vehicle whose centre keeps ``clearance`` from obstacles (see the module doc)."""
    size = (float(m.size[0]), float(m.size[1]))
    chords = []
    for poly in m.obstacles:
        p = np.asarray(poly, dtype=np.float64)
        for axis in (0, 1):  # axis 0: vertical lines, attached to the bottom/top border (y = 0 / y = H)
            other = 1 - axis
            span = size[other]
            lo_c, hi_c = float(p[:, axis].min()), float(p[:, axis].max())
            if hi_c - lo_c < 1e-6:
                continue
            for c in np.linspace(lo_c, hi_c, _SAMPLES + 2)[1:-1] + 1e-7:
                xs = _crossings(p, axis, float(c))
                if len(xs) < 2:
                    continue
                segs = list(zip(xs[0::2], xs[1::2], strict=False))
                if segs[0][0] <= _TOUCH:  # attached at the low border: pass above the tip
                    chords.append(Chord(axis, float(c), segs[0][1] + clearance, math.inf))
                if segs[-1][1] >= span - _TOUCH:  # attached at the high border: pass below the tip
                    chords.append(Chord(axis, float(c), -math.inf, segs[-1][0] - clearance))
    return chords


def forced_legs(y0: float, windows: list[tuple[float, float]], goal: tuple[float, float]) -> list[float]:
    """Lengths (m) of the legs between the forced extremes of a 1-D path from ``y0`` through ``windows`` in order
    to ``goal``: the lazy path moves only when a window forces it; moves in one direction merge into one leg."""
    p, moves = y0, []
    for lo, hi in [*windows, goal]:
        if lo > hi:  # an empty window (two chords at one level): no route; leave it to the planner
            continue
        if p < lo:
            moves.append(lo - p)
            p = lo
        elif p > hi:
            moves.append(hi - p)
            p = hi
    legs: list[float] = []
    for _, group in itertools.groupby(moves, key=lambda d: d > 0):
        legs.append(abs(sum(group)))
    return legs


def chain_legs(m: MazeMap, clearance: float) -> list[list[float]]:
    """The forced legs of each axis's chain (up to two lists, those with a turnaround only)."""
    start, goal, radius = m.start_xy, m.goal_xy, float(m.goal_radius)
    out = []
    chords = find_chords(m, clearance)
    for axis in (0, 1):
        other = 1 - axis
        s, g = float(start[axis]), float(goal[axis])
        between = [
            ch
            for ch in chords
            if ch.axis == axis and (s - ch.level) * (g - ch.level) < 0.0 and abs(g - ch.level) > radius
        ]
        between.sort(key=lambda ch: abs(ch.level - s))
        windows: list[tuple[float, float]] = []
        for _, same in itertools.groupby(between, key=lambda ch: ch.level):
            group = list(same)
            windows.append((max(ch.lo for ch in group), min(ch.hi for ch in group)))
        gy = float(goal[other])
        legs = forced_legs(float(start[other]), windows, (gy - radius, gy + radius))
        if len(legs) > 1:
            out.append(legs)
    return out


# ------------------------------------------------------------------------------------------- 1-D times
def drone_from_rest(d: float, a: float, k: float) -> float:
    """Least time (s) for ``ÿ = u − kẏ``, ``|u| ≤ a``, to cover ``d`` from rest (full thrust throughout)."""
    if d <= 0:
        return 0.0
    v = a / k
    t = d / v + 1.0 / k
    for _ in range(60):
        x = v * (t - (1 - math.exp(-k * t)) / k)
        step = (x - d) / max(v * (1 - math.exp(-k * t)), 1e-9)
        t -= step
        if abs(step) < 1e-12:
            break
    return t


def drone_rest_to_rest(d: float, a: float, k: float) -> float:
    """Least time (s) for ``ÿ = u − kẏ``, ``|u| ≤ a``, to cover ``d`` from rest to rest (thrust, then reverse)."""
    if d <= 0:
        return 0.0
    v = a / k

    def covered(t1: float) -> tuple[float, float]:
        v1 = v * (1 - math.exp(-k * t1))
        t2 = math.log((v1 + v) / v) / k
        return v * (t1 - (1 - math.exp(-k * t1)) / k) + v1 / k - v * t2, t1 + t2

    lo, hi = 0.0, 1.0
    while covered(hi)[0] < d:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if covered(mid)[0] < d else (lo, mid)
    return covered(hi)[1]


def drone_envelope_time(d: float, a: float, k: float, v0: float) -> float:
    """Least time (s) to travel ``d`` at speeds under ``a/k + (v0 − a/k)e^{−kτ}`` (speed ``v0`` ≥ a/k at first)."""
    if d <= 0:
        return 0.0
    w = a / k

    def dist(t: float) -> float:
        return w * t + (v0 - w) * (1 - math.exp(-k * t)) / k

    lo, hi = 0.0, d / max(w, 1e-9) + 1.0
    while dist(hi) < d:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if dist(mid) < d else (lo, mid)
    return hi


def car_accel_limit(spec: CarSpec) -> float:
    """The largest acceleration (m/s²) the car's own forces give in any direction, at up to its top speed.

    Braking (plus rolling resistance and drag at top speed) along the body, the rear tyres' lateral cap
    ``μmg/2`` across it, the front tyres' ``μmg/2`` across the steered wheel (up to ``max_steer``).
    """
    brake = spec.brake_force + spec.rolling_resistance + spec.drag_coefficient * spec.top_speed**2
    half = spec.grip * spec.mass * GRAVITY / 2.0
    best = 0.0
    for delta in np.linspace(0.0, spec.max_steer, 56):
        best = max(best, math.hypot(brake + half * math.sin(delta), half * (1.0 + math.cos(delta))))
    return best / spec.mass


def _const_accel(d: float, a: float, v: float, stop: bool) -> float:
    """Least time to cover ``d`` under ``|ÿ| ≤ a``, ``|ẏ| ≤ v`` from rest (to rest if ``stop``)."""
    if d <= 0:
        return 0.0
    if stop:
        return 2.0 * math.sqrt(d / a) if d <= v * v / a else d / v + v / a
    return math.sqrt(2.0 * d / a) if d <= v * v / (2.0 * a) else d / v + v / (2.0 * a)


def chain_time_contact_free(legs: list[float], spec: CarSpec | DroneSpec) -> float:
    """Least time (s) for the legs without contact: rest-to-rest legs, the last one from rest."""
    if isinstance(spec, DroneSpec):
        a, k = spec.max_accel, spec.drag
        return sum(drone_rest_to_rest(d, a, k) for d in legs[:-1]) + drone_from_rest(legs[-1], a, k)
    acc, v = car_accel_limit(spec), spec.top_speed
    return sum(_const_accel(d, acc, v, True) for d in legs[:-1]) + _const_accel(legs[-1], acc, v, False)


def chain_time(legs_free: list[float], legs_contact: list[float], spec: CarSpec | DroneSpec) -> float:
    """The chain's bound (s): the least of the contact-free time and every first-crash branch (module doc).

    Args:
        legs_free: the legs at the vehicle's clearance (no contact, no penetration).
        legs_contact: the legs at the clearance less the penetration a contact allows.
        spec: the vehicle.
    """
    best = chain_time_contact_free(legs_free, spec)
    if isinstance(spec, DroneSpec):
        a, k = spec.max_accel, spec.drag
        t0 = 0.0
        for j, d in enumerate(legs_contact):
            best = min(best, t0 + _first_crash_in_leg(d, sum(legs_contact[j + 1 :]), t0, a, k))
            t0 += drone_rest_to_rest(d, a, k)
        return best
    return min(best, sum(legs_contact) / spec.top_speed)


def _first_crash_in_leg(d: float, rest: float, t0: float, a: float, k: float, cells: int = 40) -> float:
    """A lower bound (s) on the time from ``t0`` to cover leg ``d`` and then ``rest`` metres when the first crash
    happens in this leg: before it the speed is under the from-rest envelope ``S(t) = (a/k)(1 − e^{−kt})``, after it
    under the envelope of ``a/2`` starting at ``S(t_crash)``. Minimised over how far into the leg the crash comes,
    cell by cell with each cell's pessimistic ends (both parts are monotone), so the minimum is a bound."""
    v = a / k
    at_t0 = v * (t0 - (1 - math.exp(-k * t0)) / k)

    def before(x: float) -> float:
        return drone_from_rest(at_t0 + x, a, k) - t0

    best = math.inf
    xs = np.linspace(0.0, d, cells + 1)
    for x0, x1 in itertools.pairwise(xs):
        speed = v * (1 - math.exp(-k * (t0 + before(float(x1)))))
        best = min(best, before(float(x0)) + drone_envelope_time(rest + d - float(x1), a / 2.0, k, speed))
    return best
