"""The completion time no controller can beat on a map: the time a completion-time ratio is measured against.

The vehicle's centre must cover at least the shortest path that keeps the vehicle's *geometric* minimum
clearance (half the car's width, the drone's radius) — shorter than the path planned with the planning
clearance — up to the goal radius. Along any path it can be no faster than full throttle in a straight line
from standstill, so integrating the longitudinal dynamics at full throttle over that length gives a bound:

* car: ``m·dv/dt = F_engine − c_drag·v² − F_rolling``;
* drone: ``dv/dt = a_max − k·v`` (a_max at its initial value: crashes only lower it).
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

from demo_rl.planning.planner import plan_path
from demo_rl.vehicles import CarSpec, DroneSpec, spec_for

if TYPE_CHECKING:  # planning reads maps duck-typed; maps (the generator, the checks) call the planner
    from demo_rl.maps.model import MazeMap

_DT = 1e-3


def straight_line_time(distance: float, spec: CarSpec | DroneSpec) -> float:
    """Seconds to cover ``distance`` metres from standstill at full throttle (exact to ~1 ms)."""
    if distance <= 0:
        return 0.0
    if isinstance(spec, DroneSpec):
        # Closed form: v(t) = V(1 − e^{−kt}), x(t) = V(t − (1 − e^{−kt})/k) with V = a/k; solve x(t) = d.
        k, v_max = spec.drag, spec.top_speed
        t = distance / v_max + 1.0 / k  # an upper estimate, then Newton
        for _ in range(50):
            x = v_max * (t - (1 - math.exp(-k * t)) / k)
            v = v_max * (1 - math.exp(-k * t))
            step = (x - distance) / max(v, 1e-9)
            t -= step
            if abs(step) < 1e-12:
                break
        return t
    x = v = t = 0.0
    while x < distance:
        rolling = spec.rolling_resistance if v > 0.05 else 0.0
        a = (spec.engine_force - spec.drag_coefficient * v * v - rolling) / spec.mass
        v_new = v + a * _DT
        x_new = x + 0.5 * (v + v_new) * _DT
        if x_new >= distance:
            # Linear interpolation inside the last step.
            return t + _DT * (distance - x) / (x_new - x)
        x, v, t = x_new, v_new, t + _DT
    return t


@functools.lru_cache(maxsize=512)
def _bound(map_json: str, vehicle: str) -> float:
    from demo_rl.maps.io import map_from_json

    m = map_from_json(map_json)
    spec = spec_for(vehicle)
    plan = plan_path(m, spec.min_clearance)
    return straight_line_time(max(0.0, plan.length - m.goal_radius), spec)


def lower_bound_s(m: MazeMap, vehicle: str) -> float:
    """The lower bound (s) on ``m`` for ``vehicle`` (see the module docstring)."""
    return _bound(m.to_json(), vehicle)
