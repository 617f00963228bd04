"""The car's minimum-time trajectory: the env's vehicle limits in a corridor around the smoothed line.

Curvilinear coordinates along the warm-start line (the heuristic driver's minimum-curvature line, points ``Pᵢ``
1 m apart with normals ``Nᵢ`` and curvature ``κᵣ``): the car is at ``Pᵢ + nᵢ·Nᵢ`` with heading ``χᵢ`` off the
line's tangent and speed ``vᵢ``; per interval it chooses a longitudinal acceleration ``aᵢ`` and the curvature
``κᵢ`` of its own path. With ``σ = (1 − n·κᵣ)/cos χ`` (its path length per metre of line), Euler steps in the
line's arc length::

    n⁺ = n + Δs·(1 − n·κᵣ)·tan χ,   χ⁺ = χ + Δs·(κ·σ − κᵣ),   v⁺² = v² + 2·a·Δs·σ,   Δt = 2·Δs·σ / (v + v⁺).

The rear-wheel-drive limits of the env's car: ``a`` at most the engine's acceleration at ``v`` (less drag and
rolling resistance) and at least the brakes' deceleration plus drag; ``|κ|`` at most the steering limit's
``tan(δ_max)/L``; a friction circle with the env's grip, ``a² + (v²κ)² ≤ (f·μg)²``. The offset stays inside the
corridor that keeps ``clearance`` from walls (:func:`demo_rl.drivers.path.corridor`). Start at rest on the line,
end where the line enters the goal radius; minimise the time plus a little steering and throttle change. The warm
start is the line itself with its forward–backward speed profile.

A car that starts facing well away from its line (random maps turn the start up to 180°) has to turn on the spot
first, which these coordinates cannot describe: the heuristic driver's turn-in is then simulated in the env, and
the problem starts where the car is aligned with the line (:class:`CarStart`); its time is counted in.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from demo_rl.drivers.field import DistanceField
from demo_rl.drivers.path import ReferencePath, corridor
from demo_rl.reference.solution import OcpSolution, constraint_violation
from demo_rl.vehicles import CarSpec

if TYPE_CHECKING:
    from demo_rl.maps.model import MazeMap

GRAVITY = 9.81


@dataclass(frozen=True)
class CarOcpConfig:
    """Settings of the car's optimal control problem."""

    clearance: float = 1.7
    """Distance (m) the corridor keeps from walls (half the width plus room for the body's length in turns)."""
    reach: float = 6.0
    """Farthest (m) the trajectory may move off the warm-start line."""
    grip_fraction: float = 0.88
    """The friction circle's radius as a fraction of μg (the tracker needs some grip to spare)."""
    brake_fraction: float = 0.8
    """Fraction of the brakes' deceleration the trajectory may use."""
    steer_fraction: float = 0.85
    """Fraction of the steering limit's curvature the trajectory may use."""
    goal_margin: float = 0.5
    """The trajectory ends this far (m) inside the goal radius."""
    smoothness: float = 0.5
    """Weight of the squared curvature changes (per (1/m)², against seconds)."""
    throttle_smoothness: float = 1e-4
    """Weight of the squared acceleration changes (per (m/s²)²)."""
    stride: int = 2
    """Use every this many points of the warm-start line (about 1 m apart) as knots."""
    max_iter: int = 800
    """IPOPT iteration cap."""


@dataclass(frozen=True)
class CarStart:
    """Where on the line the car's problem starts (after a turn-in by the heuristic driver, or at the start).

    Attributes:
        index: the line point.
        offset: the car's offset (m, left positive) from it.
        heading_error: the car's heading minus the line's (rad).
        speed: the car's forward speed (m/s).
        time_s: seconds already spent getting there.
    """

    index: int
    offset: float
    heading_error: float
    speed: float
    time_s: float


def start_at_rest(m: MazeMap, line: ReferencePath) -> CarStart:
    """The car at the map's start pose, at rest, on the line's first point."""
    t0 = math.atan2(line.tangents[0, 1], line.tangents[0, 0])
    err = m.start.heading - t0
    return CarStart(0, 0.0, math.atan2(math.sin(err), math.cos(err)), 0.0, 0.0)


def ipopt_options(max_iter: int) -> dict[str, Any]:
    """IPOPT's options for the car's problem: quiet, at most ``max_iter`` iterations, tolerance 1e-6 (1e-3
    acceptable after 5 iterations)."""
    return {
        "print_level": 0,
        "max_iter": max_iter,
        "sb": "yes",
        "tol": 1e-6,
        "acceptable_tol": 1e-3,
        "acceptable_iter": 5,
    }


def solve_car(
    spec: CarSpec, m: MazeMap, line: ReferencePath, config: CarOcpConfig | None = None, start: CarStart | None = None
) -> OcpSolution:
    """Solve the car's OCP along ``line`` (its ``speed`` is the warm start) from ``start`` (default: at rest at the
    line's start); the solution's times include ``start.time_s``."""
    import casadi as ca

    c = config or CarOcpConfig()
    st = start or start_at_rest(m, line)
    goal, radius = m.goal_xy, float(m.goal_radius)
    inside = np.nonzero(np.hypot(*(line.points[st.index :] - goal).T) <= radius - c.goal_margin)[0]
    last = st.index + int(inside[0]) if len(inside) else len(line.points) - 1
    idx = np.unique(np.concatenate([np.arange(st.index, last + 1, max(1, c.stride)), [last]]))
    pts, tan = line.points[idx], line.tangents[idx]
    nrm = np.stack([-tan[:, 1], tan[:, 0]], axis=1)
    kr = line.curvature[idx]
    ds = np.diff(line.s[idx])
    n = len(ds)
    lo, hi = corridor(pts, nrm, DistanceField(m), c.clearance, c.reach)
    lo, hi = np.minimum(lo, 0.0), np.maximum(hi, 0.0)  # the line itself is always allowed
    mass, drag, roll = spec.mass, spec.drag_coefficient, spec.rolling_resistance
    a_grip = c.grip_fraction * spec.grip * GRAVITY
    k_max = c.steer_fraction * math.tan(spec.max_steer) / spec.wheelbase
    brake = c.brake_fraction * spec.brake_force / mass

    opti = ca.Opti()
    off = opti.variable(n + 1)
    chi = opti.variable(n + 1)
    v = opti.variable(n + 1)
    acc = opti.variable(n)
    kap = opti.variable(n)
    opti.subject_to(off[0] == st.offset)
    opti.subject_to(v[0] == st.speed)
    opti.subject_to(chi[0] == st.heading_error)
    lo, hi = np.minimum(lo, st.offset), np.maximum(hi, st.offset)
    opti.subject_to(opti.bounded(lo, off, hi))
    end = ca.DM(pts[-1]) + off[n] * ca.DM(nrm[-1])
    opti.subject_to(ca.sumsqr(end - ca.DM(goal)) <= (radius - c.goal_margin) ** 2)
    opti.subject_to(opti.bounded(-1.2, chi, 1.2))
    opti.subject_to(opti.bounded(0.0, v, spec.top_speed))
    opti.subject_to(opti.bounded(-k_max, kap, k_max))
    total = 0
    for i in range(n):
        sig = (1 - off[i] * kr[i]) / ca.cos(chi[i])
        opti.subject_to(off[i + 1] == off[i] + ds[i] * (1 - off[i] * kr[i]) * ca.tan(chi[i]))
        opti.subject_to(chi[i + 1] == chi[i] + ds[i] * (kap[i] * sig - kr[i]))
        opti.subject_to(v[i + 1] ** 2 == v[i] ** 2 + 2 * acc[i] * ds[i] * sig)
        v2 = v[i + 1] ** 2  # drag at the end speed: the higher when accelerating, the lower when braking
        opti.subject_to(acc[i] <= (spec.engine_force - drag * v2 - roll) / mass)
        opti.subject_to(acc[i] >= -(brake + (drag * v2 + roll) / mass))
        opti.subject_to(acc[i] ** 2 + (v[i] ** 2 * kap[i]) ** 2 <= a_grip**2)
        opti.subject_to(v[i] + v[i + 1] >= 0.2)
        total = total + 2 * ds[i] * sig / (v[i] + v[i + 1])
    dk, da = kap[1:] - kap[:-1], acc[1:] - acc[:-1]
    opti.minimize(total + c.smoothness * ca.sumsqr(dk) + c.throttle_smoothness * ca.sumsqr(da))
    v_warm = np.asarray(line.speed[idx], dtype=np.float64)
    opti.set_initial(off, 0.0)
    opti.set_initial(chi, 0.0)
    opti.set_initial(v, v_warm)
    opti.set_initial(acc, np.diff(v_warm**2) / (2 * np.maximum(ds, 1e-6)))
    opti.set_initial(kap, np.clip(kr[:-1], -k_max, k_max))
    opti.solver("ipopt", {"print_time": False}, ipopt_options(c.max_iter))
    started = time.perf_counter()
    try:
        sol = opti.solve()
        ok, stats, get = True, sol.stats(), sol.value
    except RuntimeError:
        ok, stats, get = False, opti.stats(), opti.debug.value
    violation = constraint_violation(opti)
    elapsed = time.perf_counter() - started
    offv = np.asarray(get(off), dtype=np.float64).reshape(-1)
    vv = np.asarray(get(v), dtype=np.float64).reshape(-1)
    chiv = np.asarray(get(chi), dtype=np.float64).reshape(-1)
    pos = pts + offv[:, None] * nrm
    sig = (1 - offv[:-1] * kr[:-1]) / np.cos(chiv[:-1])
    dt = 2 * ds * sig / np.maximum(vv[:-1] + vv[1:], 1e-6)
    t = st.time_s + np.concatenate([[0.0], np.cumsum(dt)])
    heading = np.arctan2(tan[:, 1], tan[:, 0]) + chiv
    vel = vv[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    return OcpSolution(
        success=ok,
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
        solve_s=elapsed,
        time_s=float(t[-1]),
        t=t,
        points=pos,
        velocity=vel,
        violation=violation,
    )
