"""The completion time no controller can beat on a map: the time a completion-time ratio is measured against.

The bound is the larger of two bounds, each valid for every run the simulator can produce, less a
discretisation allowance.

**Path bound.** The vehicle's centre keeps at least its inscribed clearance ``r`` from every obstacle (half the
car's width, the drone's radius) except while it presses into one: pymunk lets shapes overlap for up to about a
sub-step of motion before pushing them apart, so :data:`PENETRATION` is taken off ``r``. The centre therefore
covers at least the shortest path at ``r − PENETRATION`` up to the goal radius. Its speed obeys the straight-line
speed law from standstill:

* drone: ``d|v|/dt = v̂·(u − k·v) ≤ a − k|v|`` with ``|u| ≤ a`` (``a`` at its initial value: crashes only halve it);
* car: ``m·dv/dt ≤ F_engine − c_drag·v² − F_rolling``: drag acts on the forward speed only, but a car whose
  velocity is off its heading (by ``β``) gets ``F·v·cos β`` from the engine and loses ``μ m g·v·|sin β|`` to the
  sliding tyres, which outweighs the drag it saves for any ``v`` up to its top speed; without sliding the tyre
  impulses do no work.

Contacts never add speed (elasticity 0.01, friction), so along any route the distance covered by time ``t`` is at
most the straight-line distance at full throttle: the time for the path length is a bound.

**Turnaround bound.** Where the route must double back around the free end of a wall that touches the border,
the position along the wall's axis has to travel out past the tip and back, and only the vehicle's acceleration
in that direction can turn it round (:mod:`demo_rl.planning.turnaround`; crashes are handled there: a crash can
turn the vehicle at once, but halves the drone's acceleration for the rest of the run; for the car a crash costs
nothing, so its turnaround bound never exceeds its path bound).

**Discretisation.** The env integrates velocity before position in every 1/60 s sub-step, which puts it ahead of
the continuous motion by half a sub-step at most, and it counts whole 50 ms steps; one sub-step
(:data:`STEP_ALLOWANCE`) is taken off.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from demo_rl.errors import PlanningError
from demo_rl.planning.planner import plan_path
from demo_rl.planning.turnaround import chain_legs, chain_time, chain_time_contact_free
from demo_rl.vehicles import CarSpec, DroneSpec, spec_for

if TYPE_CHECKING:  # planning reads maps duck-typed; maps (the generator, the checks) call the planner
    from demo_rl.maps.model import MazeMap

_DT = 1e-3
PENETRATION = 0.35
"""How far (m) a vehicle can press into an obstacle: one 1/60 s sub-step at 20 m/s plus the car's 2 cm rounding."""
STEP_ALLOWANCE = 1.0 / 60.0
"""Seconds taken off for the env's discrete integration (one physics sub-step)."""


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


@dataclass(frozen=True)
class BoundBreakdown:
    """The parts of a map's lower bound (s).

    Attributes:
        path_s: the path bound (shortest path at the inscribed clearance less the penetration, full throttle).
        turnaround_s: the turnaround bound (0 when the route doubles back around no wall end).
        turnaround_contact_free_s: the turnaround bound for runs without contact (a report, not a bound).
        bound_s: the lower bound: the larger of the two, less :data:`STEP_ALLOWANCE`.
        straight_s: the bound before turnarounds: full throttle over the shortest path at the inscribed clearance.
    """

    path_s: float
    turnaround_s: float
    turnaround_contact_free_s: float
    bound_s: float
    straight_s: float


class _ByJson:
    """A map as a cache key: equal to another by its JSON (maps are compared by value, not identity)."""

    def __init__(self, m: MazeMap) -> None:
        self.map = m
        self.json = m.to_json()

    def __hash__(self) -> int:
        return hash(self.json)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _ByJson) and other.json == self.json


@functools.lru_cache(maxsize=512)
def _breakdown(key: _ByJson, vehicle: str) -> BoundBreakdown:
    m = key.map.as_stored()  # the bound of the map as its file has it
    spec = spec_for(vehicle)
    r = spec.min_clearance
    straight = straight_line_time(max(0.0, plan_path(m, r).length - m.goal_radius), spec)
    try:
        length = plan_path(m, r - PENETRATION).length
    except PlanningError:  # pragma: no cover - a smaller clearance only opens gaps
        length = 0.0
    path = straight_line_time(max(0.0, length - m.goal_radius), spec)
    turn = free = 0.0
    for legs_free, legs_contact in zip(chain_legs(m, r), chain_legs(m, r - PENETRATION), strict=False):
        turn = max(turn, chain_time(legs_free, legs_contact, spec))
        free = max(free, chain_time_contact_free(legs_free, spec))
    bound = max(path, turn) - STEP_ALLOWANCE
    return BoundBreakdown(path, turn, free, max(bound, 0.0), straight)


def bound_breakdown(m: MazeMap, vehicle: str) -> BoundBreakdown:
    """The parts of the lower bound on ``m`` for ``vehicle`` (see the module docstring)."""
    return _breakdown(_ByJson(m), vehicle)


def lower_bound_s(m: MazeMap, vehicle: str) -> float:
    """The lower bound (s) on ``m`` for ``vehicle`` (see the module docstring)."""
    return bound_breakdown(m, vehicle).bound_s
