"""The drone's minimum-time trajectory: a point mass with the env's drag and acceleration limit, in convex cells.

Direct multiple shooting with the exact discretisation of ``v̇ = u − k·v``, ``ṗ = v`` for an input held over an
interval ``h`` (``E = e^{−kh}``)::

    v⁺ = E·v + (1 − E)/k · u,    p⁺ = p + (1 − E)/k · v + (h − (1 − E)/k)/k · u.

The knots are shared out over the free-space cells along the route (:mod:`demo_rl.reference.cells`), in
proportion to the warm start's time in each; every cell has its own interval length, the knot between two cells
lies in both. Constraints: ``|u| ≤ a`` (the env's limit), start at rest, end inside the goal radius. Cost: the
total time plus a small penalty on control changes. IPOPT (bundled with CasADi) solves it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.reference.cells import Cell
from demo_rl.reference.solution import OcpSolution, constraint_violation
from demo_rl.vehicles import DroneSpec


@dataclass(frozen=True)
class DroneOcpConfig:
    """Settings of the drone's optimal control problem."""

    interval: float = 0.15
    """Target interval length of the warm start (s)."""
    accel_fraction: float = 1.0
    """Fraction of the maximum acceleration the trajectory may use (the tracker copes with none to spare)."""
    goal_margin: float = 0.4
    """The trajectory ends this far (m) inside the goal radius."""
    smoothness: float = 1e-5
    """Weight of the squared control changes (per (m/s²)², against seconds)."""
    max_iter: int = 600
    """IPOPT iteration cap."""


def solve_drone(
    spec: DroneSpec,
    start: FloatArray,
    goal: FloatArray,
    goal_radius: float,
    cells: list[Cell],
    warm_t: FloatArray,
    warm_p: FloatArray,
    warm_v: FloatArray,
    cell_of_warm: FloatArray,
    config: DroneOcpConfig | None = None,
) -> OcpSolution:
    """Solve the drone's OCP.

    Args:
        spec: the drone.
        start: start position (at rest).
        goal: goal position.
        goal_radius: goal radius (m).
        cells: free-space cells in route order.
        warm_t: ``(M,)`` warm-start times (s), from 0.
        warm_p: ``(M, 2)`` warm-start positions.
        warm_v: ``(M, 2)`` warm-start velocities.
        cell_of_warm: ``(M,)`` the cell index of each warm-start sample (non-decreasing).
        config: the settings.
    """
    import casadi as ca

    c = config or DroneOcpConfig()
    k, a_max = spec.drag, spec.max_accel * c.accel_fraction
    n_cells = len(cells)
    # Time spent in each cell by the warm start → knots per cell.
    bounds: list[tuple[float, float]] = []
    for j in range(n_cells):
        idx = np.nonzero(cell_of_warm == j)[0]
        t0 = warm_t[idx[0]] if len(idx) else (bounds[-1][1] if bounds else 0.0)
        t1 = warm_t[min(idx[-1] + 1, len(warm_t) - 1)] if len(idx) else t0
        bounds.append((float(t0), float(t1)))
    counts = [max(2, math.ceil((t1 - t0) / c.interval)) for t0, t1 in bounds]
    n = sum(counts)
    opti = ca.Opti()
    p = opti.variable(2, n + 1)
    v = opti.variable(2, n + 1)
    u = opti.variable(2, n)
    tc = opti.variable(n_cells)
    opti.subject_to(p[:, 0] == start.reshape(2, 1))
    opti.subject_to(v[:, 0] == 0)
    i = 0
    times = np.zeros(n + 1)
    for j, cnt in enumerate(counts):
        h = tc[j] / cnt
        e = ca.exp(-k * h)
        g = (1 - e) / k
        a_mat, b_vec = cells[j].halfplanes()
        for _ in range(cnt):
            opti.subject_to(v[:, i + 1] == e * v[:, i] + g * u[:, i])
            opti.subject_to(p[:, i + 1] == p[:, i] + g * v[:, i] + (h - g) / k * u[:, i])
            opti.subject_to(ca.sumsqr(u[:, i]) <= a_max**2)
            opti.subject_to(ca.mtimes(a_mat, p[:, i + 1]) <= b_vec)
            times[i + 1] = times[i] + max(bounds[j][1] - bounds[j][0], 1e-3) / cnt
            i += 1
        opti.subject_to(tc[j] >= 1e-3)
    opti.subject_to(ca.sumsqr(p[:, n] - goal.reshape(2, 1)) <= (goal_radius - c.goal_margin) ** 2)
    du = u[:, 1:] - u[:, :-1]
    opti.minimize(ca.sum1(tc) + c.smoothness * ca.sumsqr(du))
    # Warm start: the speed-profile line, resampled at the knot times.
    opti.set_initial(p, np.stack([np.interp(times, warm_t, warm_p[:, d]) for d in range(2)]))
    opti.set_initial(v, np.stack([np.interp(times, warm_t, warm_v[:, d]) for d in range(2)]))
    dv = np.diff(np.stack([np.interp(times, warm_t, warm_v[:, d]) for d in range(2)]), axis=1)
    dt = np.maximum(np.diff(times), 1e-3)
    v_mid = np.stack([np.interp(times[:-1], warm_t, warm_v[:, d]) for d in range(2)])
    opti.set_initial(u, np.clip(dv / dt + k * v_mid, -a_max, a_max))
    opti.set_initial(tc, [max(t1 - t0, 0.05) for t0, t1 in bounds])
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": c.max_iter, "sb": "yes", "tol": 1e-6})
    t_start = time.perf_counter()
    try:
        sol = opti.solve()
        ok, stats = True, sol.stats()
        get = sol.value
    except RuntimeError:
        ok, stats = False, opti.stats()
        get = opti.debug.value
    elapsed = time.perf_counter() - t_start
    violation = constraint_violation(opti)
    tcv = np.atleast_1d(np.asarray(get(tc), dtype=np.float64))
    hs = np.repeat(tcv / np.array(counts), counts)
    t_d, p_d, v_d = densify(k, np.asarray(get(p))[:, 0], np.asarray(get(u), dtype=np.float64).T, hs)
    return OcpSolution(
        success=ok,
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
        solve_s=elapsed,
        time_s=float(np.sum(tcv)),
        t=t_d,
        points=p_d,
        velocity=v_d,
        violation=violation,
    )


def densify(
    k: float, p0: FloatArray, controls: FloatArray, intervals: FloatArray, step: float = 0.02
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times, positions and velocities every ``step`` s or less, integrating the exact dynamics from rest at ``p0``
    under the piecewise-constant ``controls`` (``(n, 2)``) held for ``intervals`` (``(n,)`` s)."""
    p, v, t = np.asarray(p0, dtype=np.float64).reshape(2).copy(), np.zeros(2), 0.0
    ts, ps, vs = [t], [p.copy()], [v.copy()]
    for uu, h in zip(controls, intervals, strict=True):
        sub = max(1, math.ceil(h / step))
        dt = h / sub
        e = math.exp(-k * dt)
        g = (1 - e) / k
        for _ in range(sub):
            p = p + g * v + (dt - g) / k * uu
            v = e * v + g * uu
            t += dt
            ts.append(t)
            ps.append(p.copy())
            vs.append(v.copy())
    return np.array(ts), np.array(ps), np.array(vs)
