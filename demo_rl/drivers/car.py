"""The heuristic car driver: pure pursuit on a minimum-curvature line with a planned speed profile.

How it drives:

1. **Line.** The planner's route is opened up into a minimum-curvature line that keeps
   :attr:`CarDriverConfig.clearance` from walls where there is room (:func:`demo_rl.drivers.path.optimise_path`);
   it leaves the car straight ahead.
2. **Speed.** The speed profile caps the speed at ``sqrt(a_lat/|κ|)``, and a backward pass limits it to what the
   brakes (plus drag) can shed before the next slower stretch, so the car brakes before the turns.
3. **Steering.** Pure pursuit from the rear axle towards the line point one lookahead ahead (the lookahead
   grows with the speed): ``δ = atan(2·L·sin α / l_d)``.
4. **Throttle.** Feed-forward of drag and rolling resistance plus a proportional term on the speed error;
   negative throttle brakes.
5. **Safety.** Every step the body outline is swept along the arc of the chosen steering for a short distance
   against the distance field (map plus the obstacles the lidar found). A blocked sweep makes it try other steering
   angles and slow down, or brake.
6. **Tight spots.** When the nose is blocked at low speed, the target is behind and a forward turn does not fit,
   or the car is stuck, a small hybrid-A* search (:mod:`demo_rl.drivers.manoeuvre`) finds forward and reverse arcs
   back onto the line a few metres ahead (a three-point turn, backing out, threading an S-bend), executed with
   re-planning when the car drifts off them. If none is found it backs up with the wheels turned towards the line.
   Unexpected obstacles found by the lidar near the line ahead trigger a re-plan of the route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from demo_rl.drivers.base import PathFollower, wrap
from demo_rl.drivers.manoeuvre import Manoeuvre, SearchConfig, arc_poses, body_outline, outline_clearance, search
from demo_rl.drivers.path import ReferencePath
from demo_rl.drivers.speed import curvature_cap, speed_profile
from demo_rl.geometry import FloatArray
from demo_rl.vehicles import CarSpec


@dataclass(frozen=True)
class CarDriverConfig:
    """Settings of :class:`HeuristicCarDriver`."""

    clearance: float = 1.9
    """Distance (m) the optimised line keeps from walls where the route allows it."""
    soft_radius: float = 6.0
    """Turns of the line tighter than this (m) are weighted up while optimising it."""
    lateral_accel: float = 8.5
    """Planned cornering acceleration (m/s²); the tyres give about 9."""
    brake_decel: float = 8.0
    """Planned braking deceleration (m/s²) on top of drag; the brakes give 12."""
    max_speed: float = 19.0
    """Speed cap (m/s)."""
    lookahead_time: float = 0.25
    """Pure-pursuit lookahead per m/s (s)."""
    lookahead_min: float = 2.5
    """Shortest lookahead (m)."""
    lookahead_max: float = 10.0
    """Longest lookahead (m)."""
    speed_gain: float = 0.6
    """Throttle per m/s of speed error."""
    preview_time: float = 0.3
    """The speed target is the lowest planned speed over this much travel (s) ahead."""
    sweep_time: float = 0.3
    """The safety sweep looks this far ahead (s of travel, plus 0.8 m)."""
    margin: float = 0.12
    """Least clearance (m) of the swept body outline."""
    turn_speed: float = 5.0
    """Speed (m/s) for turns with the target far off the nose."""
    manoeuvre_speed: float = 1.5
    """Speed (m/s) of searched manoeuvres."""
    manoeuvre_goals: tuple[float, ...] = (8.0, 13.0, 4.5)
    """Distances (m) along the line at which a manoeuvre may rejoin it, tried in this order."""
    manoeuvre_tolerance: float = 0.2
    """Re-search a manoeuvre when the car is this far (m) off its arcs."""
    manoeuvre_time: float = 20.0
    """Give up a manoeuvre after this long (s)."""
    search: SearchConfig = field(default_factory=SearchConfig)
    """Settings of the manoeuvre search."""
    reverse_speed: float = 3.0
    """Reverse speed (m/s) of the fallback back-up."""
    stuck_time: float = 0.6
    """Standing still this long (s) with throttle on means stuck."""
    reverse_time: float = 2.5
    """Longest fallback back-up (s)."""
    replan_distance: float = 5.0
    """Re-plan the route when this far (m) from the line."""
    research_manoeuvres: bool = True
    """When the car leaves a manoeuvre's arcs, search a new manoeuvre from where it is (True) or go back to driving
    and decide afresh (False: DAgger's expert, labelling states that the policy, not the expert, drove into)."""
    rejoin_route: bool = False
    """Re-plan back to the env's observed checkpoints rather than to the goal (DAgger's expert: its labels must
    agree with the checkpoints the policy sees)."""
    progress_time: float = 8.0
    """Manoeuvre when the car has not advanced a metre along the line for this long (s)."""


class HeuristicCarDriver(PathFollower):
    """Scripted car controller (see the module docstring); ``act`` returns ``[throttle, steering]``.

    Args:
        config: the settings.
    """

    vehicle: ClassVar[str] = "car"

    def __init__(self, config: CarDriverConfig | None = None) -> None:
        self.config = config or CarDriverConfig()
        super().__init__(
            self.config.clearance,
            reach=4.0,
            replan_distance=self.config.replan_distance,
            soft_radius=self.config.soft_radius,
            rejoin_route=self.config.rejoin_route,
        )
        self.mode = "drive"

    @property
    def car(self) -> CarSpec:
        """The spec of the car being driven."""
        assert isinstance(self.spec, CarSpec)
        return self.spec

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Build the line for the new episode and clear the manoeuvre state."""
        super().reset(env)
        self._outline = body_outline(self.car.length, self.car.width, 0.2)
        self.mode = "drive"
        self.mode_time = 0.0
        self.stuck = 0.0
        self.manoeuvres = 0
        self._t = 0.0
        self._best_s, self._best_t = 0.0, 0.0
        self._progress_path = self.path

    def start_direction(self) -> FloatArray | None:
        """The car's heading: the line leaves the car straight ahead when the route allows it."""
        h = self._env.vehicle_state()["heading"]  # type: ignore[attr-defined]
        return np.array([math.cos(h), math.sin(h)])

    def profile(self, path: ReferencePath) -> ReferencePath:
        """The car's speed profile along ``path``: curvature cap, then braking before slower stretches."""
        c, spec = self.config, self.car
        cap = curvature_cap(path.curvature, c.lateral_accel, c.max_speed)

        def accel(v: float, i: int) -> float:
            return (spec.engine_force - spec.drag_coefficient * v * v - spec.rolling_resistance) / spec.mass

        def decel(v: float, i: int) -> float:
            return c.brake_decel + spec.drag_coefficient * v * v / spec.mass

        return path.with_speed(speed_profile(path.s, cap, accel, decel, math.inf))

    # ---------------------------------------------------------------------------------------------- act
    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """``[throttle, steering]`` (``np.float32``) for the current state of ``env``."""
        c, spec = self.config, self.car
        assert self.path is not None
        st = self._env.vehicle_state()  # type: ignore[attr-defined]
        pos = np.array([st["x"], st["y"]])
        h, vf = st["heading"], st["v_forward"]
        if self.avoid_discovered(pos, h, max(15.0, vf * vf / (2 * c.brake_decel) + 8.0)):
            self.mode = "drive"
        if self.mode == "manoeuvre":
            action = self._manoeuvre_step(pos, h, vf)
            if action is not None:
                return action
        if self.mode == "reverse":
            action = self._reverse_step(pos, h, vf)
            if action is not None:
                return action
        self._t += self.dt
        self.track(pos)
        if self.path is not self._progress_path:  # a new route: progress starts again
            self._progress_path = self.path
            self._best_s, self._best_t = 0.0, self._t
        path = self.path
        s_here = path.s[self.index]
        lookahead = float(np.clip(c.lookahead_time * abs(vf) + c.lookahead_min, c.lookahead_min, c.lookahead_max))
        target = path.point_at(s_here + lookahead)
        alpha = self._bearing(pos, h, target)

        # Target behind: turn forward if the arc fits and reaches it, else manoeuvre.
        if abs(alpha) > math.radians(60) and vf < c.turn_speed + 1.0:
            radius = spec.wheelbase / math.tan(spec.max_steer)
            side = math.copysign(1.0, alpha)
            half = 0.5 * spec.wheelbase
            centre = (
                pos
                - half * np.array([math.cos(h), math.sin(h)])
                + side * radius * np.array([-math.sin(h), math.cos(h)])
            )
            inside = float(np.hypot(*(target - centre))) < 0.95 * radius
            if inside or (
                abs(alpha) > math.radians(100) and self._sweep(pos, h, -side, abs(alpha) * radius * 1.1) < c.margin
            ):
                return self._recover(pos, h, vf, s_here)
        # No progress along the line for a while (circling, dithering at an obstacle): manoeuvre.
        if s_here > self._best_s + 1.0:
            self._best_s, self._best_t = s_here, self._t
        elif self._t - self._best_t > c.progress_time:
            self._best_t = self._t
            return self._recover(pos, h, vf, s_here)

        steer = self._pursuit(pos, h, target)
        v_ref = path.min_speed(s_here, s_here + max(1.0, abs(vf) * c.preview_time))
        if abs(alpha) > math.radians(35):
            v_ref = min(v_ref, c.turn_speed)

        # Safety: the body swept along the chosen arc for a short distance (nothing beyond the goal matters).
        # The line itself keeps its clearance; this catches tracking errors and what the lidar found.
        horizon = float(np.clip(c.sweep_time * abs(vf) + 0.8, 0.8, 5.0))
        horizon = min(horizon, max(0.5, float(np.hypot(*(self.goal - pos))) - self.maze_map.goal_radius + 0.5))
        if self._sweep(pos, h, steer, horizon) < c.margin:
            best = self._best_clear_steer(pos, h, horizon, target)
            if best is not None:
                steer = best
                v_ref = min(v_ref, max(1.5, 0.7 * vf))
            else:
                v_ref = 0.0
                if vf < 0.5:
                    return self._recover(pos, h, vf, s_here)

        throttle = self._throttle(vf, v_ref)
        if throttle > 0.2 and abs(vf) < 0.4:
            self.stuck += self.dt
            if self.stuck > c.stuck_time:
                return self._recover(pos, h, vf, s_here)
        else:
            self.stuck = 0.0
        return np.array([throttle, steer], dtype=np.float32)

    # --------------------------------------------------------------------------------------- steering
    def _bearing(self, pos: FloatArray, h: float, target: FloatArray) -> float:
        """Angle (rad, CCW) of ``target`` seen from the rear axle, relative to the heading."""
        half = 0.5 * self.car.wheelbase
        rx, ry = pos[0] - half * math.cos(h), pos[1] - half * math.sin(h)
        return wrap(math.atan2(target[1] - ry, target[0] - rx) - h)

    def _pursuit(self, pos: FloatArray, h: float, target: FloatArray) -> float:
        """Pure-pursuit steering command towards ``target``."""
        spec = self.car
        half = 0.5 * spec.wheelbase
        dist = max(math.hypot(target[0] - pos[0] + half * math.cos(h), target[1] - pos[1] + half * math.sin(h)), 1e-6)
        delta = math.atan2(2.0 * spec.wheelbase * math.sin(self._bearing(pos, h, target)), dist)
        return float(np.clip(-delta / spec.max_steer, -1.0, 1.0))

    def _best_clear_steer(self, pos: FloatArray, h: float, horizon: float, target: FloatArray) -> float | None:
        """Among a few steering angles whose sweep is clear, the one ending nearest ``target``; None if none is."""
        cands = np.array([-1.0, -0.6, -0.3, 0.0, 0.3, 0.6, 1.0])
        poses = arc_poses(
            self.car,
            pos[0],
            pos[1],
            h,
            cands,
            np.full(len(cands), horizon),
            np.linspace(0.0, 1.0, max(2, math.ceil(horizon / 0.3)) + 1)[1:],
        )
        clear = np.min(outline_clearance(self.field, self._outline, poses), axis=1)  # type: ignore[arg-type]
        ok = np.nonzero(clear >= self.config.margin)[0]
        if len(ok) == 0:
            return None
        miss = np.hypot(poses[ok, -1, 0] - target[0], poses[ok, -1, 1] - target[1])
        return float(cands[ok[int(np.argmin(miss))]])

    def _throttle(self, vf: float, v_ref: float) -> float:
        """Throttle holding forward speed ``v_ref`` (never reversing)."""
        spec = self.car
        ff = (spec.drag_coefficient * vf * abs(vf) + spec.rolling_resistance) / spec.engine_force
        thr = ff + self.config.speed_gain * (v_ref - vf)
        if vf < 0.3:
            thr = max(thr, 0.0)  # never reverse by accident
        return float(np.clip(thr, -1.0, 1.0))

    def _sweep(self, pos: FloatArray, h: float, steer: float, distance: float) -> float:
        """Least clearance (m) of the body outline driven ``distance`` m (negative: backwards) along ``steer``."""
        n = max(2, math.ceil(abs(distance) / 0.3))
        poses = arc_poses(self.car, pos[0], pos[1], h, np.array([steer]), np.array([distance]), np.arange(1, n + 1) / n)
        return float(np.min(outline_clearance(self.field, self._outline, poses)))  # type: ignore[arg-type]

    # -------------------------------------------------------------------------------------- recovery
    def _recover(self, pos: FloatArray, h: float, vf: float, s_here: float) -> np.ndarray:
        """Start a searched manoeuvre back onto the line, or the fallback back-up if none is found."""
        assert self.path is not None
        self.stuck = 0.0
        self.mode_time = 0.0
        for ahead in self.config.manoeuvre_goals:
            if self._plan_manoeuvre(pos, h, s_here + ahead):
                self.mode = "manoeuvre"
                self.manoeuvres += 1
                action = self._manoeuvre_step(pos, h, vf)
                if action is not None:
                    return action
        self.mode = "reverse"
        self._rev_start = pos.copy()
        self._rev_target = self.path.point_at(s_here + max(6.0, self.config.lookahead_min))
        action = self._reverse_step(pos, h, vf)
        return action if action is not None else np.array([-1.0, 0.0], dtype=np.float32)

    def _plan_manoeuvre(self, pos: FloatArray, h: float, s_goal: float) -> bool:
        assert self.path is not None and self.field is not None
        i = self.path.index_at(s_goal)
        goal, t = self.path.points[i], self.path.tangents[i]
        m = search(
            self.field,
            self._outline,
            self.car,
            (float(pos[0]), float(pos[1]), float(h)),
            goal,
            math.atan2(t[1], t[0]),
            self.config.search,
        )
        if m is None:
            return False
        self._man: Manoeuvre = m
        self._man_i = 0
        self._man_start = (float(pos[0]), float(pos[1]), float(h))
        self._man_goal = s_goal
        return True

    def _manoeuvre_step(self, pos: FloatArray, h: float, vf: float) -> np.ndarray | None:
        """One step along the searched arcs, or None when the manoeuvre is over."""
        c = self.config
        self.mode_time += self.dt
        m = self._man
        n = len(m.steer)
        # Advance past the arcs whose end the car has reached or passed.
        while self._man_i < n:
            px, py, ph = m.poses[self._man_i]
            along = ((pos[0] - px) * math.cos(ph) + (pos[1] - py) * math.sin(ph)) * m.direction[self._man_i]
            if along < -0.05 and math.hypot(pos[0] - px, pos[1] - py) > 0.25:
                break
            self._man_i += 1
        if self._man_i >= n or self.mode_time > c.manoeuvre_time:
            self.mode = "drive"
            return None
        # Pinned against something the map and the lidar did not show: search again from here.
        self.stuck = self.stuck + self.dt if abs(vf) < 0.1 else 0.0
        if self.stuck > c.stuck_time:
            self.stuck = 0.0
            if not self._plan_manoeuvre(pos, h, self._man_goal):
                self.mode = "drive"
                return None
        i = self._man_i
        start = self._man_start if i == 0 else tuple(m.poses[i - 1])
        if self._off_arc(pos, start, m.steer[i], m.direction[i] * c.search.step) > c.manoeuvre_tolerance:
            if not c.research_manoeuvres or not self._plan_manoeuvre(pos, h, self._man_goal):
                self.mode = "drive"
                return None
            return self._manoeuvre_step(pos, h, vf)
        # Slow down towards the end of this run of arcs if the direction changes after it.
        run_end = i
        while run_end + 1 < n and m.direction[run_end + 1] == m.direction[i]:
            run_end += 1
        remaining = float(np.hypot(*(m.poses[run_end, :2] - pos)))
        v_target = c.manoeuvre_speed
        if run_end + 1 < n:
            v_target = min(v_target, max(0.4, math.sqrt(2.0 * 1.5 * remaining)))
        if m.direction[i] > 0:
            throttle = self._throttle(vf, v_target)
        else:
            throttle = -float(np.clip(0.5 * (v_target + vf) + 0.1, -1.0, 1.0)) if vf < 0.3 else -1.0
        return np.array([throttle, m.steer[i]], dtype=np.float32)

    def _off_arc(self, pos: FloatArray, start: tuple[float, ...], steer: float, distance: float) -> float:
        """Distance (m) of ``pos`` from the arc of ``steer`` from pose ``start`` (extended a little both ways)."""
        poses = arc_poses(
            self.car,
            start[0],
            start[1],
            start[2],
            np.array([steer]),
            np.array([distance]),
            np.linspace(-0.25, 1.25, 13),
        )[0]
        return float(np.min(np.hypot(poses[:, 0] - pos[0], poses[:, 1] - pos[1])))

    def _reverse_step(self, pos: FloatArray, h: float, vf: float) -> np.ndarray | None:
        """One step of the fallback back-up, or None when it is over.

        It backs up with the wheels turned so that the nose swings towards the frozen target, until driving
        forward towards it is clear again (after at least a metre), the rear is blocked, or time runs out.
        """
        c = self.config
        self.mode_time += self.dt
        alpha = self._bearing(pos, h, self._rev_target)
        desired = float(np.clip(alpha / math.radians(15), -1.0, 1.0))
        backed = float(np.hypot(*(pos - self._rev_start)))
        fwd_steer = self._pursuit(pos, h, self._rev_target)
        forward_clear = abs(alpha) < math.radians(100) and self._ok(self._sweep(pos, h, fwd_steer, 3.0), pos, h)
        steer = None
        if not (backed > 1.0 and forward_clear) and self.mode_time <= c.reverse_time:
            reach = max(1.0, -vf * 0.6 + 0.8)
            for cand in sorted({desired, -1.0, -0.5, 0.0, 0.5, 1.0}, key=lambda x: abs(x - desired)):
                if self._ok(self._sweep(pos, h, cand, -reach), pos, h):
                    steer = cand
                    break
        if steer is None:
            self.mode = "drive"
            self.stuck = 0.0
            return None
        throttle = -1.0 if vf > -c.reverse_speed else 0.0
        return np.array([throttle, steer], dtype=np.float32)

    def _ok(self, sweep_clearance: float, pos: FloatArray, h: float) -> bool:
        """A sweep is acceptable when it keeps the margin, or, already closer, moves no closer to anything."""
        if sweep_clearance >= self.config.margin:
            return True
        here = self._sweep(pos, h, 0.0, 1e-3)
        return sweep_clearance > 0.03 and sweep_clearance >= here - 0.005
