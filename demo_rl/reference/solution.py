"""What an optimal-control solve returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from demo_rl.geometry import FloatArray


@dataclass(frozen=True)
class OcpSolution:
    """A solved (or failed) minimum-time problem.

    Attributes:
        success: IPOPT converged to a (locally) optimal, feasible point.
        status: IPOPT's return status.
        iterations: IPOPT iterations.
        solve_s: wall-clock seconds in the solver.
        time_s: the trajectory's duration (s): the optimiser's time.
        t: ``(N,)`` knot times (s).
        points: ``(N, 2)`` positions (m).
        velocity: ``(N, 2)`` velocities (m/s).
        violation: the largest constraint violation of the returned point (inf: not known).
    """

    success: bool
    status: str
    iterations: int
    solve_s: float
    time_s: float
    t: FloatArray
    points: FloatArray
    velocity: FloatArray
    violation: float = float("inf")

    @property
    def usable(self) -> bool:
        """Converged, or stopped at a point that satisfies the constraints (to 1e-4): a trajectory to track."""
        return self.success or self.violation <= 1e-4

    @property
    def speed(self) -> FloatArray:
        """``(N,)`` speeds (m/s)."""
        return np.asarray(np.hypot(self.velocity[:, 0], self.velocity[:, 1]))


def constraint_violation(opti: Any) -> float:
    """The largest constraint violation (≥ 0) at a CasADi ``Opti``'s current (debug) point."""
    g = np.asarray(opti.debug.value(opti.g), dtype=np.float64).reshape(-1)
    lbg = np.asarray(opti.debug.value(opti.lbg), dtype=np.float64).reshape(-1)
    ubg = np.asarray(opti.debug.value(opti.ubg), dtype=np.float64).reshape(-1)
    return float(np.max(np.maximum(lbg - g, 0.0) + np.maximum(g - ubg, 0.0), initial=0.0))
