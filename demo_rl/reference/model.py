"""A map's reference trajectory and how it was found, as kept in the cache."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.text import plural


@dataclass(frozen=True)
class Reference:
    """A near-time-optimal trajectory of one vehicle on one map, and the time the env achieved along it.

    Attributes:
        fingerprint: the map's :meth:`~demo_rl.maps.model.MazeMap.fingerprint`.
        map: the map's name when it was built.
        vehicle: "car" or "drone".
        version: the solver settings' version (:data:`demo_rl.reference.build.VERSION`).
        method: "ocp" (the optimiser's trajectory, tracked) or "profile" (the speed-profile line, tracked).
        status: one line: the solver's outcome, and why the profile line was used if it was.
        optimiser_s: the optimiser's own time (s), None when it failed.
        profile_s: the speed-profile line's planned time (s), from rest.
        reference_s: the tracked time (s): what the simulator achieved driving the chosen line; None if the
            tracker did not finish.
        crashes: crashes of the tracked run.
        solve_s: wall-clock seconds of the whole build (cells, solve, tracking).
        ocp_solve_s: wall-clock seconds in IPOPT.
        iterations: IPOPT iterations (-1 when no solve ran).
        points: ``(N, 2)`` the chosen line (m).
        speed: ``(N,)`` its planned speed (m/s), as the tracker is given it.
        tracker: the tracker settings of the tracked run (:func:`~demo_rl.reference.tracker.tracker_for`).
        tracked: ``(M, 2)`` the tracked run's positions, one per env step.
    """

    fingerprint: str
    map: str
    vehicle: str
    version: str
    method: str
    status: str
    optimiser_s: float | None
    profile_s: float
    reference_s: float | None
    crashes: int
    solve_s: float
    ocp_solve_s: float
    iterations: int
    points: FloatArray
    speed: FloatArray
    tracked: FloatArray
    tracker: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (arrays as nested lists, rounded to the millimetre)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for k in ("points", "speed", "tracked"):
            d[k] = np.round(np.asarray(d[k], dtype=np.float64), 3).tolist()
        return d

    def to_json(self) -> str:
        """The reference as JSON text."""
        return json.dumps(self.to_dict(), allow_nan=False)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Reference:
        """Read what :meth:`to_dict` wrote (raises KeyError/TypeError/ValueError on a malformed dict)."""
        kw = {k: d[k] for k in Reference.__dataclass_fields__}
        kw["points"] = np.asarray(kw["points"], dtype=np.float64).reshape(-1, 2)
        kw["speed"] = np.asarray(kw["speed"], dtype=np.float64).reshape(-1)
        kw["tracked"] = np.asarray(kw["tracked"], dtype=np.float64).reshape(-1, 2)
        return Reference(**kw)

    def summary(self) -> str:
        """One line: times, solve time and status."""
        opt = "—" if self.optimiser_s is None else f"{self.optimiser_s:.2f} s"
        ref = "DNF" if self.reference_s is None else f"{self.reference_s:.2f} s"
        return (
            f"{self.map} ({self.vehicle}): reference {ref} tracked ({self.method}, {plural(self.crashes, 'crash')}), "
            f"optimiser {opt}, profile line {self.profile_s:.2f} s; built in {self.solve_s:.1f} s "
            f"(IPOPT {self.ocp_solve_s:.1f} s, {self.iterations} iterations): {self.status}"
        )
