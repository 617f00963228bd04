"""What an optimal-control solve returns."""

from __future__ import annotations

from dataclasses import dataclass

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
    """

    success: bool
    status: str
    iterations: int
    solve_s: float
    time_s: float
    t: FloatArray
    points: FloatArray
    velocity: FloatArray

    @property
    def speed(self) -> FloatArray:
        """``(N,)`` speeds (m/s)."""
        return np.asarray(np.hypot(self.velocity[:, 0], self.velocity[:, 1]))
