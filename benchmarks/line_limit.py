"""How fast could the heuristic driver's own line be driven at the physical limits? An estimate beside the lower
bound, for reading the time target ("within 1.5× of the lower bound").

For each built-in map the driver is reset on the map and its optimised line (the one it follows, with its
clearance) is taken as it is. Two speed profiles along that line, both from standstill, each the classic
two-pass construction of ``demo_rl.drivers.speed`` up to the goal radius:

* the driver's plan: its own limits (car: lateral 8.5 m/s², braking 8 m/s², 19 m/s; drone: 95 % of its
  acceleration, 17.5 m/s);
* the physical limit: car lateral μ·g (``CarSpec.grip`` · 9.81), full brake force, full engine force, the
  drag's top speed; drone all of its acceleration shared between turning and speeding up (the friction circle
  the driver uses), the drag's top speed.

The second is an *estimate*, not a bound: another line (wider turns, the lower bound's smaller clearance) can
be faster, and the car's combined braking-and-turning grip, its steering lock and its sliding are ignored, which
make it slower. The lower bound (``demo_rl.planning.lower_bound``) is full throttle along the shortest path.

Usage: ``python benchmarks/line_limit.py [car|drone]`` (both by default).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from demo_rl.drivers import make_driver
from demo_rl.drivers.path import ReferencePath
from demo_rl.drivers.speed import curvature_cap, speed_profile
from demo_rl.envs.rollout import run_episode
from demo_rl.finetune.vec import env_class
from demo_rl.maps.builtin import BUILTIN_NAMES, builtin_map
from demo_rl.planning.lower_bound import lower_bound_s
from demo_rl.vehicles import CarSpec, DroneSpec, spec_for

G = 9.81


def profile_time(path: ReferencePath, speed: np.ndarray, end_s: float) -> float:
    """Seconds to cover ``path`` from its start to arc length ``end_s`` at ``speed`` (trapezoidal in 1/v)."""
    s, v = path.s, speed
    t = 0.0
    for i in range(1, len(s)):
        if s[i - 1] >= end_s:
            break
        ds = min(s[i], end_s) - s[i - 1]
        t += ds / max(0.5 * (v[i - 1] + v[i]), 1e-6)
    return t


def car_speeds(path: ReferencePath, spec: CarSpec, lateral: float, brake: float, v_max: float) -> np.ndarray:
    cap = curvature_cap(path.curvature, lateral, v_max)

    def accel(v: float, i: int) -> float:
        return (spec.engine_force - spec.drag_coefficient * v * v - spec.rolling_resistance) / spec.mass

    def decel(v: float, i: int) -> float:
        return brake + spec.drag_coefficient * v * v / spec.mass

    return speed_profile(path.s, cap, accel, decel, 0.0)


def drone_speeds(path: ReferencePath, spec: DroneSpec, a: float, v_max: float) -> np.ndarray:
    k, kappa = spec.drag, np.abs(path.curvature)
    k2 = np.maximum(kappa, 1e-9) ** 2
    x = (-k * k + np.sqrt(k**4 + 4.0 * k2 * a * a)) / (2.0 * k2)
    cap = np.minimum(v_max, np.minimum(np.sqrt(np.maximum(x, 0.0)), a / k))

    def side(v: float, i: int) -> float:
        return float(math.sqrt(max(a * a - (v * v * kappa[i]) ** 2, 0.0)))

    return speed_profile(path.s, cap, lambda v, i: side(v, i) - k * v, lambda v, i: side(v, i) + k * v, 0.0)


def main(vehicle: str) -> None:
    spec = spec_for(vehicle)
    print(f"{vehicle}: seconds (× lower bound)")
    print("map | lower bound | driver's episode | driver's plan on its line | its line at the physical limit")
    for name in BUILTIN_NAMES:
        m = builtin_map(name)
        env = env_class(vehicle)(map=m)
        driver = make_driver("heuristic", vehicle, env)
        episode = run_episode(driver, env, seed=0).info["time_s"]
        env.reset(seed=0)
        driver.reset(env)
        path = driver.path  # type: ignore[attr-defined]
        end = float(path.s[-1]) - m.goal_radius
        if isinstance(spec, CarSpec):
            c = driver.config  # type: ignore[attr-defined]
            plan = car_speeds(path, spec, c.lateral_accel, c.brake_decel, c.max_speed)
            limit = car_speeds(path, spec, spec.grip * G, spec.brake_force / spec.mass, math.inf)
        else:
            c = driver.config  # type: ignore[attr-defined]
            plan = drone_speeds(path, spec, c.accel_budget * spec.max_accel, c.max_speed)
            limit = drone_speeds(path, spec, spec.max_accel, math.inf)
        lb = lower_bound_s(m, vehicle)
        cells = [episode, profile_time(path, plan, end), profile_time(path, limit, end)]
        print(f"{name} | {lb:.2f} | " + " | ".join(f"{t:.2f} ({t / lb:.2f})" for t in cells), flush=True)
        env.close()


if __name__ == "__main__":
    for v in sys.argv[1:] or ["car", "drone"]:
        main(v)
