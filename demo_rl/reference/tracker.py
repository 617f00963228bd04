"""The tracking controllers that drive a reference line in the env: the heuristic drivers on another line.

:class:`ReferenceCarDriver` and :class:`ReferenceDroneDriver` are the heuristic drivers of :mod:`demo_rl.drivers`
(pure pursuit with speed control; the drone's velocity law) whose line and speed profile are a given reference
instead of their own minimum-curvature line. Everything else (safety sweeps, re-planning when far off the line,
the drone's slower profile after a crash) is theirs.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.drivers.car import CarDriverConfig, HeuristicCarDriver
from demo_rl.drivers.drone import DroneDriverConfig, HeuristicDroneDriver
from demo_rl.drivers.path import ReferencePath, resample
from demo_rl.geometry import FloatArray
from demo_rl.vehicles import vehicle_info

LINE_SPACING = 1.0
"""Point spacing of the tracked line (m), as the heuristic drivers'."""
LEAD = 3.0
"""Where the planned speed rises, the tracker is asked for the speed this far (m) ahead."""


def lead_rises(s: FloatArray, speed: FloatArray, lead: float) -> FloatArray:
    """``speed`` where it rises replaced by the speed ``lead`` metres further on (at most the rise's peak).

    Where the line accelerates it does so at the vehicle's limit; asking the tracker for a speed a little ahead
    gives full throttle instead of a lagging speed loop (and at the start, where the planned speed is 0, any
    motion at all), while the turn that limits the rise still caps it.
    """
    v = np.asarray(speed, dtype=np.float64)
    out = v.copy()
    if lead <= 0:
        return out
    peak = v[-1]
    for i in range(len(v) - 2, -1, -1):
        if v[i] < v[i + 1]:
            j = min(int(np.searchsorted(s, s[i] + lead)), len(v) - 1)
            out[i] = min(max(v[i], v[j]) if v[j] >= v[i] else peak, peak)
        else:
            peak = v[i]
    return out


def line_with_speed(
    points: FloatArray, speed: FloatArray, spacing: float = LINE_SPACING, lead: float = LEAD
) -> ReferencePath:
    """``points`` resampled about ``spacing`` apart, with ``speed`` interpolated along the arc length and its
    rising stretches led by ``lead`` m (:func:`lead_rises`; 0: as planned)."""
    p = np.asarray(points, dtype=np.float64)
    keep = np.concatenate([[True], np.hypot(*np.diff(p, axis=0).T) > 1e-6])
    p, v = p[keep], np.asarray(speed, dtype=np.float64)[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    q = resample(p, spacing)
    sq = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(q, axis=0).T))])
    return ReferencePath.from_points(q, lead_rises(sq, np.interp(sq * (s[-1] / max(sq[-1], 1e-9)), s, v), lead))


class _Tracks:
    """Mixin: after the driver's reset, swap its line for the reference line."""

    line: ReferencePath | None = None
    path: ReferencePath | None
    index: int

    def use_line(self, line: ReferencePath) -> None:
        """Drive ``line`` (with its speeds) from the next reset on."""
        self.line = line

    def _swap(self) -> None:
        if self.line is not None:
            self.path = self.line
            self.index = 0


class ReferenceCarDriver(HeuristicCarDriver, _Tracks):
    """The heuristic car driver on a given line (:meth:`use_line`)."""

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Reset the driver, then take the reference line."""
        super().reset(env)
        self._swap()
        self._progress_path = self.path


class ReferenceDroneDriver(HeuristicDroneDriver, _Tracks):
    """The heuristic drone driver on a given line (:meth:`use_line`)."""

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Reset the driver, then take the reference line."""
        super().reset(env)
        self._swap()


CAR_LOOKAHEADS = ((0.25, 2.5), (0.18, 2.0), (0.12, 1.5))
"""Pure-pursuit lookaheads ``(s per m/s, least m)`` the car tracker tries on an optimised line: the heuristic
driver's, and two shorter ones (the optimised line's tighter turns at higher speed are cut with a long one)."""


DRONE_STIFF = {"lateral_gain": 3.0, "lateral_speed": 5.0, "velocity_gain": 5.0}
"""Stiffer drone tracking gains (the optimised line runs closer to the walls than the driver's own)."""


def tracker_settings(vehicle: str, optimised: bool) -> list[dict[str, float]]:
    """The tracker settings tried on a line: on the optimiser's, rising speeds led by :data:`LEAD` and (car) each
    of :data:`CAR_LOOKAHEADS`, (drone) the driver's gains and :data:`DRONE_STIFF`; on the profile line, the
    heuristic driver itself (``driver``: its own line and profile)."""
    if not optimised:
        return [{"driver": 1.0}]
    if vehicle_info(vehicle).steered:
        return [{"lead": LEAD, "lookahead_time": t, "lookahead_min": d} for t, d in CAR_LOOKAHEADS]
    return [{"lead": LEAD}, {"lead": LEAD, **DRONE_STIFF}]


def tracker_for(
    vehicle: str, points: FloatArray, speed: FloatArray, settings: dict[str, float] | None = None
) -> ReferenceCarDriver | ReferenceDroneDriver:
    """The tracking controller of ``vehicle`` on the line ``points`` with ``speed``, with ``settings`` (``lead``;
    for the car ``lookahead_time``, ``lookahead_min``; for the drone ``lateral_gain``, ``lateral_speed``,
    ``velocity_gain``; see :func:`tracker_settings`). ``driver`` (true): the heuristic driver on its own line, which
    is the profile line (``points`` and ``speed`` are then not used)."""
    st = dict(settings or {})
    d: ReferenceCarDriver | ReferenceDroneDriver
    if st.get("driver"):  # the heuristic driver on its own line (the profile line)
        return ReferenceCarDriver() if vehicle_info(vehicle).steered else ReferenceDroneDriver()
    line = line_with_speed(points, speed, lead=st.pop("lead", 0.0))
    if vehicle_info(vehicle).steered:
        base = CarDriverConfig()
        cfg = CarDriverConfig(
            lookahead_time=float(st.get("lookahead_time", base.lookahead_time)),
            lookahead_min=float(st.get("lookahead_min", base.lookahead_min)),
        )
        d = ReferenceCarDriver(cfg)
    else:
        drone = DroneDriverConfig()
        d = ReferenceDroneDriver(
            DroneDriverConfig(
                lateral_gain=float(st.get("lateral_gain", drone.lateral_gain)),
                lateral_speed=float(st.get("lateral_speed", drone.lateral_speed)),
                velocity_gain=float(st.get("velocity_gain", drone.velocity_gain)),
            )
        )
    d.use_line(line)
    return d
