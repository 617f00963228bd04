"""The heuristic drone driver: velocity tracking along a minimum-curvature line with an acceleration-aware profile.

How it flies:

1. **Line.** As for the car (:func:`demo_rl.drivers.path.optimise_path`), keeping
   :attr:`DroneDriverConfig.clearance` from walls where there is room.
2. **Speed.** At speed ``v`` on a curve of curvature ``κ`` the drone needs ``v²κ`` sideways and ``drag·v`` forwards
   out of its acceleration budget ``a`` (a fraction of the *current* maximum), so the cap solves
   ``(v²κ)² + (drag·v)² = a²``; the backward pass brakes with what is left, ``sqrt(a² − (v²κ)²) + drag·v``. The
   profile is rebuilt whenever a crash halves the maximum acceleration (read from the observation's last slot).
3. **Control.** A PD law on velocity: the desired velocity is the planned speed along the line's tangent plus a
   correction towards the line; the command is ``K·(v_des − v)`` plus drag compensation plus the centripetal
   feed-forward ``v²κ`` (read a little ahead), divided by the maximum acceleration and clipped to the unit disc.
4. **Safety.** Near a wall (the distance field, with what the lidar found) the command loses its component towards
   the wall, the approach is braked and a push away is added. Unexpected obstacles near the line ahead trigger a
   re-plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from demo_rl.drivers.base import PathFollower, world_velocity
from demo_rl.drivers.path import ReferencePath
from demo_rl.drivers.speed import speed_profile
from demo_rl.geometry import FloatArray
from demo_rl.vehicles import DroneSpec


@dataclass(frozen=True)
class DroneDriverConfig:
    """Settings of :class:`HeuristicDroneDriver`."""

    clearance: float = 1.6
    """Distance (m) the optimised line keeps from walls where the route allows it."""
    soft_radius: float = 4.0
    """Turns of the line tighter than this (m) are weighted up while optimising it."""
    accel_budget: float = 0.95
    """Fraction of the current maximum acceleration the speed profile plans with."""
    max_speed: float = 17.5
    """Speed cap (m/s)."""
    velocity_gain: float = 3.0
    """Acceleration per m/s of velocity error (1/s)."""
    lateral_gain: float = 1.5
    """Sideways correction speed per m off the line (1/s)."""
    lateral_speed: float = 3.0
    """Cap of the sideways correction speed (m/s)."""
    lookahead_time: float = 0.1
    """The centripetal feed-forward reads the curvature this far ahead (s of travel)."""
    preview_time: float = 0.2
    """The speed target is the lowest planned speed over this much travel (s) ahead."""
    safety_distance: float = 0.35
    """Below this clearance (m) of the body the drone brakes towards walls and pushes away."""
    replan_distance: float = 4.0
    """Re-plan the route when this far (m) from the line."""
    rejoin_route: bool = False
    """Re-plan back to the env's observed checkpoints rather than to the goal (DAgger's expert: its labels must
    agree with the checkpoints the policy sees)."""


class HeuristicDroneDriver(PathFollower):
    """Scripted drone controller (see the module docstring); ``act`` returns ``[accel_x, accel_y]``.

    Args:
        config: the settings.
    """

    vehicle: ClassVar[str] = "drone"

    def __init__(self, config: DroneDriverConfig | None = None) -> None:
        self.config = config or DroneDriverConfig()
        super().__init__(
            self.config.clearance,
            reach=4.0,
            replan_distance=self.config.replan_distance,
            soft_radius=self.config.soft_radius,
            rejoin_route=self.config.rejoin_route,
        )

    @property
    def drone(self) -> DroneSpec:
        """The spec of the drone being flown."""
        assert isinstance(self.spec, DroneSpec)
        return self.spec

    def prepare(self, env: Any) -> None:
        """Start the episode at the full maximum acceleration (the speed profile depends on it)."""
        self.max_accel = float(self.drone.max_accel)
        # Where the observation holds it: not always last, the standstill clock may come after it.
        layout = env.unwrapped.observation_layout
        self._accel_slot = next(f.start for f in layout if f.name == "max_accel")

    def profile(self, path: ReferencePath) -> ReferencePath:
        """The speed profile for the current maximum acceleration."""
        c, k = self.config, self.drone.drag
        a = c.accel_budget * self.max_accel
        kappa = np.abs(path.curvature)
        # Largest v with (v²κ)² + (k v)² ≤ a²: x = v² solves κ²x² + k²x − a² = 0.
        k2 = np.maximum(kappa, 1e-9) ** 2
        x = (-k * k + np.sqrt(k**4 + 4.0 * k2 * a * a)) / (2.0 * k2)
        cap = np.minimum(c.max_speed, np.minimum(np.sqrt(np.maximum(x, 0.0)), a / k))

        def side(v: float, i: int) -> float:
            return float(math.sqrt(max(a * a - (v * v * kappa[i]) ** 2, 0.0)))

        def accel(v: float, i: int) -> float:
            return side(v, i) - k * v

        def decel(v: float, i: int) -> float:
            return side(v, i) + k * v

        return path.with_speed(speed_profile(path.s, cap, accel, decel, math.inf))

    # ---------------------------------------------------------------------------------------------- act
    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """``[accel_x, accel_y]`` (``np.float32``) for the current state of ``env``."""
        c, spec = self.config, self.drone
        max_accel = float(obs[self._accel_slot]) * spec.max_accel
        if max_accel < self.max_accel * 0.999:  # a crash halved it: slower profile
            self.max_accel = max_accel
            assert self.path is not None
            self.path = self.profile(self.path)
        st = self._env.vehicle_state()  # type: ignore[attr-defined]
        pos = np.array([st["x"], st["y"]])
        vel = world_velocity(st)
        speed = float(np.hypot(*vel))
        self.avoid_discovered(pos, 0.0, max(10.0, speed * speed / (2.0 * c.accel_budget * self.max_accel) + 6.0))
        self.track(pos)
        path = self.path
        assert path is not None
        i = self.index
        s_here = path.s[i]
        t = path.tangents[i]
        normal = np.array([-t[1], t[0]])
        lateral = float((pos - path.points[i]) @ normal)
        v_ref = path.min_speed(s_here, s_here + max(0.5, speed * c.preview_time))
        correction = float(np.clip(-c.lateral_gain * lateral, -c.lateral_speed, c.lateral_speed))
        # Track the velocity along the line here; the centripetal feed-forward reads a little ahead (lag).
        j = path.index_at(s_here + speed * c.lookahead_time)
        t_j = path.tangents[j]
        centripetal = v_ref * v_ref * float(path.curvature[j]) * np.array([-t_j[1], t_j[0]])
        acc = c.velocity_gain * (v_ref * t + correction * normal - vel) + spec.drag * vel + centripetal
        acc = self._safe(acc, pos, vel)
        u = acc / max(self.max_accel, 1e-6)
        norm = float(np.hypot(*u))
        if norm > 1.0:
            u = u / norm
        return u.astype(np.float32)

    def _safe(self, acc: FloatArray, pos: FloatArray, vel: FloatArray) -> FloatArray:
        """``acc`` without its push towards a wall closer than the safety distance, plus braking and a push away."""
        assert self.field is not None
        c = self.config
        probe = 0.25
        pts = pos + np.array([[0.0, 0.0], [probe, 0.0], [-probe, 0.0], [0.0, probe], [0.0, -probe]])
        d = self.field.distance(pts)
        clearance = float(d[0]) - self.drone.radius
        if clearance >= c.safety_distance:
            return acc
        grad = np.array([d[1] - d[2], d[3] - d[4]]) / (2 * probe)
        g = float(np.hypot(*grad))
        if g < 1e-9:
            return acc
        away = grad / g
        toward = float(acc @ away)
        if toward < 0.0:
            acc = acc - toward * away
        closing = max(0.0, -float(vel @ away))
        depth = (c.safety_distance - clearance) / c.safety_distance
        return acc + (c.velocity_gain * closing + depth * self.max_accel) * away
