"""Build a map's reference: warm start, optimal control, tracking in the env, fallback, cache.

1. **Warm start.** The heuristic driver's minimum-curvature line (:func:`demo_rl.drivers.path.optimise_path`) with
   its forward–backward speed profile (:mod:`demo_rl.drivers.speed`), started from rest.
2. **Optimal control.** Drone: :mod:`demo_rl.reference.drone_ocp` in the cells of :mod:`demo_rl.reference.cells`.
   The car has no optimal control problem yet: its reference is the profile line.
3. **Tracking.** Each line (the optimiser's, and the profile line) is driven in the real env by the tracking
   controller (:mod:`demo_rl.reference.tracker`); the reference is the faster finished run, so its time
   ``reference_s`` is one the simulator achieved. A failed solve is said in one line (``status``) and leaves the
   profile line.
4. **Cache.** Kept per map fingerprint, vehicle and :data:`VERSION` (:mod:`demo_rl.reference.cache`).
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from demo_rl.drivers import make_driver
from demo_rl.drivers.field import DistanceField
from demo_rl.drivers.path import ReferencePath
from demo_rl.envs.rollout import run_episode
from demo_rl.errors import ConfigError
from demo_rl.geometry import FloatArray
from demo_rl.reference.cache import load_cached, store
from demo_rl.reference.cells import route_cells
from demo_rl.reference.drone_ocp import DroneOcpConfig, solve_drone
from demo_rl.reference.model import Reference
from demo_rl.reference.solution import OcpSolution
from demo_rl.reference.tracker import LEAD, line_with_speed, tracker_for
from demo_rl.vehicles import VEHICLES, CarSpec, DroneSpec

if TYPE_CHECKING:
    from demo_rl.maps.model import MazeMap

SOLVER_VERSION = "1"
"""Bumped whenever the problem formulation changes (with the settings' hash, the cache key's version)."""
EPISODE_SEED = 0
"""The ``env.reset`` seed of the tracking runs (the maps have no random part without unexpected obstacles)."""


@dataclass(frozen=True)
class ReferenceConfig:
    """Settings of the reference builder."""

    drone_cell_clearance: float = 0.85
    """Distance (m) the drone's cells keep from walls: its radius plus a margin for tracking."""
    drone: DroneOcpConfig = field(default_factory=DroneOcpConfig)
    """The drone's optimal control problem."""
    lead: float = LEAD
    """Where the optimiser's speed rises, the tracker reads it this far ahead (m)."""

    @property
    def version(self) -> str:
        """:data:`SOLVER_VERSION` and a short hash of the settings (part of the cache key)."""
        return SOLVER_VERSION + "-" + hashlib.sha256(repr(self).encode()).hexdigest()[:8]


def _env(m: MazeMap, vehicle: str) -> Any:
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.envs.drone import DroneMazeEnv

    return CarMazeEnv(map=m) if vehicle == "car" else DroneMazeEnv(map=m)


def from_rest(path: ReferencePath, spec: CarSpec | DroneSpec) -> FloatArray:
    """``path.speed`` limited by what full throttle reaches from standstill (a forward pass)."""
    v = np.asarray(path.speed, dtype=np.float64).copy()
    v[0] = 0.0
    for i in range(1, len(v)):
        u = v[i - 1]
        if isinstance(spec, DroneSpec):
            a = spec.max_accel - spec.drag * u
        else:
            a = (spec.engine_force - spec.drag_coefficient * u * u - spec.rolling_resistance) / spec.mass
        v[i] = min(v[i], math.sqrt(max(u * u + 2.0 * max(a, 0.0) * (path.s[i] - path.s[i - 1]), 0.0)))
    return v


def line_time(s: FloatArray, v: FloatArray) -> FloatArray:
    """Times (s) along arc lengths ``s`` at speeds ``v`` (trapezoidal in 1/v, speeds floored at 0.3 m/s)."""
    w = np.maximum(v, 0.3)
    return np.concatenate([[0.0], np.cumsum(np.diff(s) * 2.0 / (w[1:] + w[:-1]))])


def _track(
    m: MazeMap, vehicle: str, points: FloatArray, speed: FloatArray, lead: float
) -> tuple[float | None, int, FloatArray]:
    env = _env(m, vehicle)
    roll = run_episode(tracker_for(vehicle, line_with_speed(points, speed, lead=lead)), env, EPISODE_SEED)
    env.close()
    t = float(roll.info["time_s"]) if roll.info["success"] else None
    return t, int(roll.info["collisions"]), roll.positions


def solve(m: MazeMap, vehicle: str, line: ReferencePath, config: ReferenceConfig) -> OcpSolution | None:
    """The optimal control solve of ``vehicle`` on ``m``, warm-started from ``line`` (speeds from rest); None for
    the car (no optimal control problem yet: its reference is the speed-profile line)."""
    if vehicle == "car":
        return None
    spec = DroneSpec()
    t = line_time(line.s, line.speed)
    cells, owner = route_cells(DistanceField(m), line.points, config.drone_cell_clearance)
    vel = line.tangents * line.speed[:, None]
    return solve_drone(
        spec, m.start_xy, m.goal_xy, float(m.goal_radius), cells, t, line.points, vel, owner, config.drone
    )


def build_reference(m: MazeMap, vehicle: str, config: ReferenceConfig | None = None) -> Reference:
    """Build the reference of ``vehicle`` on ``m`` (no cache; see the module docstring)."""
    if vehicle not in VEHICLES:
        raise ConfigError(f"unknown vehicle {vehicle!r} (expected 'car' or 'drone')")
    cfg = config or ReferenceConfig()
    started = time.perf_counter()
    env = _env(m, vehicle)
    env.reset(seed=EPISODE_SEED)
    driver = make_driver("heuristic", vehicle, env)
    driver.reset(env)
    path: ReferencePath = driver.path  # type: ignore[attr-defined]
    spec = env.vehicle_spec
    env.close()
    line = path.with_speed(from_rest(path, spec))
    profile_s = float(line_time(line.s, line.speed)[-1])
    sol = solve(m, vehicle, line, cfg)
    runs: list[tuple[str, float | None, int, FloatArray, FloatArray, FloatArray, float]] = []
    if sol is not None and sol.success:
        runs.append(("ocp", *_track(m, vehicle, sol.points, sol.speed, cfg.lead), sol.points, sol.speed, cfg.lead))
    # The profile line is tracked with the driver's own profile (it starts at the cap, so the car sets off at once).
    runs.append(("profile", *_track(m, vehicle, path.points, path.speed, 0.0), path.points, path.speed, 0.0))
    finished = [r for r in runs if r[1] is not None]
    best = min(finished, key=lambda r: r[1] or 0.0) if finished else runs[0]
    method, tracked_s, crashes, tracked, points, speed, lead = best
    if sol is None:
        status = "no optimal control problem for the car yet: the speed-profile line is the reference"
    elif not sol.success:
        status = f"IPOPT failed ({sol.status}); fell back to the speed-profile line"
    elif method == "profile":
        ocp_t = runs[0][1]
        how = "did not finish" if ocp_t is None else f"took {ocp_t:.2f} s"
        status = f"solved ({sol.status}), but its tracked run {how}; the speed-profile line tracked faster"
    else:
        status = f"solved ({sol.status})"
    return Reference(
        fingerprint=m.fingerprint(),
        map=m.name,
        vehicle=vehicle,
        version=cfg.version,
        method=method,
        status=status,
        optimiser_s=round(sol.time_s, 4) if sol is not None and sol.success else None,
        profile_s=round(profile_s, 4),
        reference_s=tracked_s,
        crashes=crashes,
        solve_s=round(time.perf_counter() - started, 3),
        ocp_solve_s=round(sol.solve_s, 3) if sol is not None else 0.0,
        iterations=sol.iterations if sol is not None else -1,
        points=points,
        speed=speed,
        tracked=tracked,
        lead=lead,
    )


def reference_for(
    m: MazeMap, vehicle: str, config: ReferenceConfig | None = None, *, use_cache: bool = True
) -> Reference:
    """The reference of ``vehicle`` on ``m``: from the cache when it holds one for this map content, vehicle and
    solver version, else built (and stored)."""
    cfg = config or ReferenceConfig()
    if use_cache:
        hit = load_cached(m.fingerprint(), vehicle, cfg.version)
        if hit is not None:
            return hit
    ref = build_reference(m, vehicle, cfg)
    if use_cache:
        store(ref)
    return ref
