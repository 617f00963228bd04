"""The heuristic car driver: pure pursuit on a minimum-curvature line with a planned speed profile.

How it drives:

1. **Line.** The planner's route is opened up into a minimum-curvature line that keeps
   :attr:`CarDriverConfig.clearance` from walls (:func:`demo_rl.drivers.path.optimise_path`).
2. **Speed.** The speed profile caps the speed at ``sqrt(a_lat/|κ|)`` and then adds what the engine can reach
   (``(F − c·v² − rolling)/m``) and what the brakes can shed, so the car brakes before the turns.
3. **Steering.** Pure pursuit from the rear axle towards the line point one lookahead ahead (the lookahead
   grows with the speed): ``δ = atan(2·L·sin α / l_d)``.
4. **Throttle.** Feed-forward of drag and rolling resistance plus a proportional term on the speed error;
   negative throttle brakes.
5. **Safety.** Every step the body outline is swept along the arc of the chosen steering for a
   short distance against the distance field (with the discovered obstacles). A blocked sweep makes it try other
   steering angles and slow down, or brake.
6. **Recovery.** When the target is behind and a forward turn does not fit, or when the car stands still against
   something, it reverses with the steering turned so that the nose swings towards the line, then drives on.
   Unexpected obstacles found by the lidar near the line ahead trigger a re-plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.drivers.base import PathFollower, wrap
from demo_rl.drivers.path import ReferencePath
from demo_rl.drivers.speed import curvature_cap, speed_profile
from demo_rl.errors import ConfigError
from demo_rl.geometry import FloatArray
from demo_rl.vehicles import CarSpec


@dataclass(frozen=True)
class CarDriverConfig:
    """Settings of :class:`HeuristicCarDriver`."""

    clearance: float = 1.9
    """Distance (m) the optimised line keeps from walls where the route allows it."""
    lateral_accel: float = 6.5
    """Planned cornering acceleration (m/s²); the tyres give about 9."""
    brake_decel: float = 8.0
    """Planned braking deceleration (m/s²) on top of drag; the brakes give 12."""
    accel_fraction: float = 0.9
    """Fraction of the full-throttle acceleration the profile plans with."""
    max_speed: float = 19.0
    """Speed cap (m/s)."""
    lookahead_time: float = 0.35
    """Pure-pursuit lookahead per m/s (s)."""
    lookahead_min: float = 3.0
    """Shortest lookahead (m)."""
    lookahead_max: float = 10.0
    """Longest lookahead (m)."""
    speed_gain: float = 0.6
    """Throttle per m/s of speed error."""
    preview_time: float = 0.3
    """The speed target is the lowest planned speed over this much travel (s) ahead."""
    margin: float = 0.12
    """Least clearance (m) of the swept body outline."""
    turn_speed: float = 3.5
    """Speed (m/s) for turns with the target far off the nose."""
    reverse_speed: float = 3.0
    """Reverse speed (m/s) when recovering."""
    stuck_time: float = 0.6
    """Standing still this long (s) with throttle on means stuck."""
    reverse_time: float = 2.5
    """Longest reverse manoeuvre (s)."""
    replan_distance: float = 5.0
    """Re-plan when this far (m) from the line."""


class HeuristicCarDriver(PathFollower):
    """Scripted car controller (see the module docstring); ``act`` returns ``[throttle, steering]``."""

    def __init__(self, config: CarDriverConfig | None = None) -> None:
        self.config = config or CarDriverConfig()
        super().__init__(self.config.clearance, reach=4.0, replan_distance=self.config.replan_distance)
        self._outline = _outline(CarSpec().length, CarSpec().width, 0.2)

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Build the line for the new episode and clear the manoeuvre state."""
        super().reset(env)
        if not isinstance(self.spec, CarSpec):
            raise ConfigError("the heuristic car driver needs a car env")
        self._outline = _outline(self.spec.length, self.spec.width, 0.2)
        self.mode = "drive"
        self.mode_time = 0.0
        self.stuck = 0.0

    # ------------------------------------------------------------------------------------------ profile
    def profile(self, path: ReferencePath) -> ReferencePath:
        """The car's speed profile along ``path``."""
        c, spec = self.config, self.spec
        assert isinstance(spec, CarSpec)
        cap = curvature_cap(path.curvature, c.lateral_accel, c.max_speed)

        def accel(v: float, i: int) -> float:
            return c.accel_fraction * (spec.engine_force - spec.drag_coefficient * v * v - spec.rolling_resistance) / spec.mass

        def decel(v: float, i: int) -> float:
            return c.brake_decel + spec.drag_coefficient * v * v / spec.mass

        return path.with_speed(speed_profile(path.s, cap, accel, decel, math.inf))

    # ---------------------------------------------------------------------------------------------- act
    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """``[throttle, steering]`` for the current state of ``env``."""
        c, spec = self.config, self.spec
        assert isinstance(spec, CarSpec) and self.path is not None
        st = self._env.vehicle_state()  # type: ignore[attr-defined]
        pos = np.array([st["x"], st["y"]])
        h, vf = st["heading"], st["v_forward"]
        if self.discover(pos, h):
            self.update_hulls()
            if self.blocked_ahead(max(15.0, vf * vf / (2 * c.brake_decel) + 8.0), self.clearance - 0.4):
                self.replan(pos)
        if self.mode == "reverse":
            action = self._reverse(pos, h, vf)
            if action is not None:
                return action
        self.track(pos)
        path = self.path
        s_here = path.s[self.index]
        lookahead = float(np.clip(c.lookahead_time * abs(vf) + c.lookahead_min, c.lookahead_min, c.lookahead_max))
        target = path.point_at(s_here + lookahead)
        alpha = self._bearing(pos, h, target)

        # Target behind: turn forward if the arc fits, else reverse first.
        if abs(alpha) > math.radians(100) and vf < c.turn_speed + 1.0:
            steer_turn = -math.copysign(1.0, alpha)
            arc = abs(alpha) * spec.wheelbase / math.tan(spec.max_steer) * 1.1
            if self._sweep(pos, h, steer_turn, 1.0, arc) < c.margin:
                return self._start_reverse(pos, h, vf, s_here)

        steer = self._pursuit(pos, h, target)
        v_ref = path.min_speed(s_here, s_here + max(1.0, abs(vf) * c.preview_time))
        if abs(alpha) > math.radians(35):
            v_ref = min(v_ref, c.turn_speed)

        # Safety: the footprint along the chosen arc for a short distance (nothing beyond the goal matters).
        horizon = float(np.clip(0.6 * abs(vf) + 1.5, 1.5, 8.0))
        horizon = min(horizon, max(0.5, float(np.hypot(*(self.goal - pos))) - self.maze_map.goal_radius + 0.5))
        if self._sweep(pos, h, steer, 1.0, horizon) < c.margin:
            best = self._best_clear_steer(pos, h, horizon, target)
            if best is not None:
                steer = best
                v_ref = min(v_ref, max(1.5, 0.7 * vf))
            else:
                v_ref = 0.0
                if vf < 0.5:
                    return self._start_reverse(pos, h, vf, s_here)

        throttle = self._throttle(vf, v_ref)
        if throttle > 0.2 and abs(vf) < 0.4:
            self.stuck += self.dt
            if self.stuck > c.stuck_time:
                return self._start_reverse(pos, h, vf, s_here)
        else:
            self.stuck = 0.0
        return np.array([throttle, steer], dtype=np.float32)

    # ------------------------------------------------------------------------------------------ helpers
    def _bearing(self, pos: FloatArray, h: float, target: FloatArray) -> float:
        """Angle (rad, CCW) of ``target`` seen from the rear axle, relative to the heading."""
        half = 0.5 * self.spec.wheelbase  # type: ignore[union-attr]
        rx, ry = pos[0] - half * math.cos(h), pos[1] - half * math.sin(h)
        return wrap(math.atan2(target[1] - ry, target[0] - rx) - h)

    def _pursuit(self, pos: FloatArray, h: float, target: FloatArray) -> float:
        """Pure-pursuit steering command towards ``target``."""
        spec = self.spec
        assert isinstance(spec, CarSpec)
        half = 0.5 * spec.wheelbase
        dist = max(math.hypot(target[0] - pos[0] + half * math.cos(h), target[1] - pos[1] + half * math.sin(h)), 1e-6)
        delta = math.atan2(2.0 * spec.wheelbase * math.sin(self._bearing(pos, h, target)), dist)
        return float(np.clip(-delta / spec.max_steer, -1.0, 1.0))

    def _best_clear_steer(self, pos: FloatArray, h: float, horizon: float, target: FloatArray) -> float | None:
        """Among a few steering angles whose sweep is clear, the one ending nearest ``target``; None if none is."""
        best, best_d = None, math.inf
        for cand in (-1.0, -0.6, -0.3, 0.0, 0.3, 0.6, 1.0):
            if self._sweep(pos, h, cand, 1.0, horizon) >= self.config.margin:
                end = self._arc_end(pos, h, cand, horizon)
                d = float(np.hypot(*(end - target)))
                if d < best_d:
                    best, best_d = cand, d
        return best

    def _throttle(self, vf: float, v_ref: float) -> float:
        spec, c = self.spec, self.config
        assert isinstance(spec, CarSpec)
        ff = (spec.drag_coefficient * vf * abs(vf) + spec.rolling_resistance) / spec.engine_force
        thr = ff + c.speed_gain * (v_ref - vf)
        if vf < 0.3:
            thr = max(thr, 0.0)  # never reverse by accident
        return float(np.clip(thr, -1.0, 1.0))

    def _start_reverse(self, pos: FloatArray, h: float, vf: float, s_here: float) -> np.ndarray:
        """Begin backing up; the target is frozen at a line point a little ahead."""
        assert self.path is not None
        self.mode = "reverse"
        self.mode_time = 0.0
        self.stuck = 0.0
        self._rev_start = pos.copy()
        self._rev_target = self.path.point_at(s_here + max(6.0, self.config.lookahead_min))
        action = self._reverse(pos, h, vf)
        return action if action is not None else np.array([-1.0, 0.0], dtype=np.float32)

    def _reverse(self, pos: FloatArray, h: float, vf: float) -> np.ndarray | None:
        """One step of the reverse manoeuvre, or None when it is over.

        It backs up with the wheels turned so that the nose swings towards the frozen target, until driving
        forward towards it is clear again (after at least a metre), the rear is blocked, or time runs out.
        """
        c = self.config
        self.mode_time += self.dt
        alpha = self._bearing(pos, h, self._rev_target)
        desired = float(np.clip(alpha / math.radians(15), -1.0, 1.0))
        backed = float(np.hypot(*(pos - self._rev_start)))
        fwd_steer = self._pursuit(pos, h, self._rev_target)
        forward_clear = abs(alpha) < math.radians(100) and self._ok(self._sweep(pos, h, fwd_steer, 1.0, 3.0), pos, h)
        steer = None
        if not (backed > 1.0 and forward_clear) and self.mode_time <= c.reverse_time:
            reach = max(1.0, -vf * 0.6 + 0.8)
            for cand in sorted({desired, -1.0, -0.5, 0.0, 0.5, 1.0}, key=lambda x: abs(x - desired)):
                if self._ok(self._sweep(pos, h, cand, -1.0, reach), pos, h):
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
        here = self._sweep(pos, h, 0.0, 1.0, 1e-3)
        return sweep_clearance > 0.03 and sweep_clearance >= here - 0.005

    def _arc_end(self, pos: FloatArray, h: float, steer: float, distance: float) -> FloatArray:
        poses = self._arc(pos, h, steer, distance, 2)
        return poses[-1, :2]

    def _arc(self, pos: FloatArray, h: float, steer: float, distance: float, n: int) -> FloatArray:
        """``(n, 3)`` centre poses ``(x, y, heading)`` along the arc of ``steer`` (signed ``distance``)."""
        spec = self.spec
        assert isinstance(spec, CarSpec)
        kappa = math.tan(-steer * spec.max_steer) / spec.wheelbase
        s = distance * np.arange(1, n + 1) / n
        heads = h + kappa * s
        half = 0.5 * spec.wheelbase
        rx, ry = pos[0] - half * math.cos(h), pos[1] - half * math.sin(h)
        if abs(kappa) > 1e-6:
            px = rx + (np.sin(heads) - math.sin(h)) / kappa
            py = ry - (np.cos(heads) - math.cos(h)) / kappa
        else:
            px = rx + s * math.cos(h)
            py = ry + s * math.sin(h)
        return np.stack([px + half * np.cos(heads), py + half * np.sin(heads), heads], axis=1)

    def _sweep(self, pos: FloatArray, h: float, steer: float, direction: float, distance: float) -> float:
        """Least clearance (m) of the body outline driven ``distance`` m (``direction`` ±1) along ``steer``'s arc."""
        assert self.field is not None
        poses = self._arc(pos, h, steer, direction * distance, max(2, math.ceil(distance / 0.3)))
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        ox, oy = self._outline[:, 0][None, :], self._outline[:, 1][None, :]
        px = poses[:, 0:1] + ox * c - oy * s
        py = poses[:, 1:2] + ox * s + oy * c
        return float(np.min(self.field.distance(np.stack([px.ravel(), py.ravel()], axis=1))))


def _outline(length: float, width: float, spacing: float) -> FloatArray:
    """Points (body frame) along the rectangle's outline, at most ``spacing`` apart."""
    hl, hw = length / 2.0, width / 2.0
    corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, hw]])
    pts = []
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        k = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing))
        pts.append(a + (b - a) * (np.arange(k)[:, None] / k))
    return np.concatenate(pts, axis=0)
