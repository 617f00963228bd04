"""Build a map's reference: warm start, optimal control, tracking in the env, fallback, cache.

1. **Warm start.** The heuristic driver's minimum-curvature line (:func:`demo_rl.drivers.path.optimise_path`) with
   its forward–backward speed profile (:mod:`demo_rl.drivers.speed`), started from rest.
2. **Optimal control.** Drone: :mod:`demo_rl.reference.drone_ocp` in the cells of :mod:`demo_rl.reference.cells`.
   Car: :mod:`demo_rl.reference.car_ocp` in a corridor around the line.
3. **Tracking.** Each line (the optimiser's, and the profile line) is driven in the real env by the tracking
   controller (:mod:`demo_rl.reference.tracker`); the reference is the faster finished run, so its time
   ``reference_s`` is one the simulator achieved. A failed solve is said in one line (``status``) and leaves the
   profile line.
4. **Cache.** Kept per map fingerprint, vehicle and :data:`VERSION` (:mod:`demo_rl.reference.cache`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from demo_rl.drivers import make_driver
from demo_rl.drivers.base import wrap
from demo_rl.drivers.field import DistanceField
from demo_rl.drivers.path import ReferencePath
from demo_rl.envs.registration import env_class
from demo_rl.envs.rollout import run_episode
from demo_rl.geometry import FloatArray
from demo_rl.reference import tracker
from demo_rl.reference.cache import load_cached, store
from demo_rl.reference.car_ocp import CarOcpConfig, CarStart, solve_car, start_at_rest
from demo_rl.reference.cells import route_cells
from demo_rl.reference.drone_ocp import DroneOcpConfig, solve_drone
from demo_rl.reference.model import Reference
from demo_rl.reference.solution import OcpSolution
from demo_rl.reference.tracker import tracker_for, tracker_settings
from demo_rl.vehicles import STEERED, CarSpec, DroneSpec, vehicle_info

if TYPE_CHECKING:
    from demo_rl.maps.model import MazeMap

SOLVER_VERSION = "3"
"""Bumped whenever the problem formulation changes (with the settings' hash, the cache key's version)."""
MAX_START_ANGLE = math.radians(30.0)
"""A car starting further than this off its line's direction turns in first (the heuristic driver's manoeuvre)."""
EPISODE_SEED = 0
"""The ``env.reset`` seed of the tracking runs (the maps have no random part without unexpected obstacles)."""


@dataclass(frozen=True)
class ReferenceConfig:
    """Settings of the reference builder."""

    drone_cell_clearance: float = 1.0
    """Distance (m) the drone's cells keep from walls: its radius plus a margin for tracking."""
    drone: DroneOcpConfig = field(default_factory=DroneOcpConfig)
    """The drone's optimal control problem."""
    car: CarOcpConfig = field(default_factory=CarOcpConfig)
    """The car's optimal control problem."""

    @property
    def version(self) -> str:
        """:data:`SOLVER_VERSION` and a short hash of the settings and the tracker's (part of the cache key)."""
        settings = (self, tracker.CAR_LOOKAHEADS, tracker.DRONE_STIFF, tracker.LEAD, MAX_START_ANGLE, TURNED_IN)
        return SOLVER_VERSION + "-" + hashlib.sha256(repr(settings).encode()).hexdigest()[:8]


def _env(m: MazeMap, vehicle: str) -> Any:
    return env_class(vehicle)(map=m)


def from_rest(path: ReferencePath, spec: CarSpec | DroneSpec, start: int = 0, v0: float = 0.0) -> FloatArray:
    """``path.speed`` limited by what full throttle reaches from speed ``v0`` at point ``start`` (a forward pass;
    the points before ``start`` keep their speeds)."""
    v = np.asarray(path.speed, dtype=np.float64).copy()
    v[start] = min(v[start], v0)
    for i in range(start + 1, len(v)):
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


def with_tail(points: FloatArray, speed: FloatArray, goal: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``points`` (which end inside the goal radius) continued straight to the goal, so that the tracker has a line
    to follow until the episode ends; the tail keeps the last speed."""
    if float(np.hypot(*(points[-1] - goal))) < 0.5:
        return points, speed
    return np.concatenate([points, goal[None, :]]), np.concatenate([speed, speed[-1:]])


@dataclass(frozen=True)
class _Run:
    method: str
    settings: dict[str, float]
    time_s: float | None
    crashes: int
    positions: FloatArray
    points: FloatArray
    speed: FloatArray


def _track(m: MazeMap, vehicle: str, method: str, points: FloatArray, speed: FloatArray, optimised: bool) -> list[_Run]:
    """Drive the line in the env once per tracker setting."""
    env = _env(m, vehicle)
    runs = []
    for st in tracker_settings(vehicle, optimised):
        roll = run_episode(tracker_for(vehicle, points, speed, st), env, EPISODE_SEED)
        t = float(roll.info["time_s"]) if roll.info["success"] else None
        runs.append(_Run(method, st, t, int(roll.info["collisions"]), roll.positions, points, speed))
    env.close()
    return runs


TURNED_IN = math.radians(15.0)
"""The car counts as turned in once its heading is this close to its line's (and it is on the line, moving)."""


def turn_in(m: MazeMap, max_s: float = 30.0) -> CarStart | None:
    """Drive the heuristic car from the start until it is aligned with its line (see :mod:`car_ocp`); None if it
    re-planned, finished or took longer than ``max_s`` first."""
    env = _env(m, STEERED)
    obs, _ = env.reset(seed=EPISODE_SEED)
    driver: Any = make_driver("heuristic", STEERED, env)
    driver.reset(env)
    line = driver.path
    hint = 0
    for _ in range(round(max_s / env.control_dt)):
        st = env.vehicle_state()
        pos = np.array([st["x"], st["y"]])
        if driver.path is not line:
            break
        if driver.mode == "drive" and st["v_forward"] > 1.0:
            j, dist = line.closest(pos, hint)
            hint = j
            t = line.tangents[j]
            err = wrap(st["heading"] - math.atan2(t[1], t[0]))
            if abs(err) < TURNED_IN and dist < 1.0 and j > 0:
                off = float((pos - line.points[j]) @ np.array([-t[1], t[0]]))
                env.close()
                return CarStart(j, off, err, float(st["v_forward"]), float(env.sim_time))
        obs, _, terminated, truncated, _ = env.step(driver.act(obs, env))
        if terminated or truncated:
            break
    env.close()
    return None


def car_start(m: MazeMap, line: ReferencePath) -> CarStart | None:
    """Where the car's problem starts: at rest at the start when the car faces along its line, else after the
    heuristic driver's turn-in (None if that fails)."""
    st = start_at_rest(m, line)
    return st if abs(st.heading_error) <= MAX_START_ANGLE else turn_in(m)


def solve(
    m: MazeMap, vehicle: str, line: ReferencePath, config: ReferenceConfig, start: CarStart | None = None
) -> OcpSolution | None:
    """The optimal control solve of ``vehicle`` on ``m``, warm-started from ``line`` (speeds from rest; the car
    from ``start``)."""
    if vehicle_info(vehicle).steered:
        sol = solve_car(CarSpec(), m, line, config.car, start)
        if not sol.usable:  # e.g. a line tighter than 85 % of the steering limit, or a corridor too narrow
            relaxed = dataclasses.replace(config.car, steer_fraction=1.0, clearance=min(config.car.clearance, 1.2))
            again = solve_car(CarSpec(), m, line, relaxed, start)
            if again.usable:
                return dataclasses.replace(
                    again,
                    status=again.status + ", relaxed: full steering, 1.2 m corridor",
                    solve_s=sol.solve_s + again.solve_s,
                )
        return sol
    spec = DroneSpec()
    t = line_time(line.s, line.speed)
    cells, owner = route_cells(DistanceField(m), line.points, config.drone_cell_clearance)
    vel = line.tangents * line.speed[:, None]
    return solve_drone(
        spec, m.start_xy, m.goal_xy, float(m.goal_radius), cells, t, line.points, vel, owner, config.drone
    )


def build_reference(m: MazeMap, vehicle: str, config: ReferenceConfig | None = None) -> Reference:
    """Build the reference of ``vehicle`` on ``m`` (no cache; see the module docstring)."""
    steered = vehicle_info(vehicle).steered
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
    start = car_start(m, path) if steered else None
    sol: OcpSolution | None
    if steered and start is None:
        sol, note = None, "the car must turn round at the start and the heuristic's turn-in did not settle"
    else:
        if start is not None and start.index > 0:
            line = path.with_speed(from_rest(path, spec, start.index, start.speed))
        sol, note = solve(m, vehicle, line, cfg, start), ""
    runs: list[_Run] = []
    if sol is not None and sol.usable:
        pts, spd = with_tail(sol.points, sol.speed, m.goal_xy)
        if start is not None and start.index > 0:  # the turn-in as the heuristic drives it, then the optimum
            pts = np.concatenate([path.points[: start.index], pts])
            spd = np.concatenate([path.speed[: start.index], spd])
        runs += _track(m, vehicle, "ocp", pts, spd, True)
    # The profile line: the heuristic driver itself, on its own line with its own profile.
    runs += _track(m, vehicle, "profile", path.points, path.speed, False)
    finished = [r for r in runs if r.time_s is not None]
    best = min(finished, key=lambda r: r.time_s or 0.0) if finished else runs[-1]
    ocp_runs = [r for r in runs if r.method == "ocp"]
    ocp_t = min((r.time_s for r in ocp_runs if r.time_s is not None), default=None)
    turned = f"; after a {start.time_s:.2f} s turn-in" if start is not None and start.index > 0 else ""
    if sol is None:
        status = f"no optimal control solve ({note}): the speed-profile line is the reference"
    elif not sol.usable:
        status = f"IPOPT failed ({sol.status}); fell back to the speed-profile line"
    elif best.method == "profile":
        how = "did not finish" if ocp_t is None else f"took {ocp_t:.2f} s"
        status = f"solved ({sol.status}){turned}, but its tracked run {how}; the speed-profile line tracked faster"
    elif sol.success:
        status = f"solved ({sol.status}){turned}"
    else:
        status = f"stopped at a feasible point ({sol.status}){turned}"
    return Reference(
        fingerprint=m.fingerprint(),
        map=m.name,
        vehicle=vehicle,
        version=cfg.version,
        method=best.method,
        status=status,
        optimiser_s=round(sol.time_s, 4) if sol is not None and sol.usable else None,
        profile_s=round(profile_s, 4),
        reference_s=best.time_s,
        crashes=best.crashes,
        solve_s=round(time.perf_counter() - started, 3),
        ocp_solve_s=round(sol.solve_s, 3) if sol is not None else 0.0,
        iterations=sol.iterations if sol is not None else -1,
        points=best.points,
        speed=best.speed,
        tracked=best.positions,
        tracker=best.settings,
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
