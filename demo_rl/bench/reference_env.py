"""The straightforward implementation of the maze envs, kept as the benchmark's reference and as a test oracle.

Same task and physics as :mod:`demo_rl.envs.base`, written the obvious way: the car's tyre and drive
impulses through pymunk's ``apply_impulse_at_world_point``, the lidar as one ``segment_query_first`` per ray,
observation and checkpoint logic in numpy. The fast env must produce the same trajectories (to rounding).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk

from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.config import CHECKPOINT_CLIP, CHECKPOINT_SCALE, LIDAR_RANGE, VELOCITY_CLIP, VELOCITY_SCALE
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.envs.lidar import reference_lidar
from demo_rl.envs.physics import GRAVITY, VEHICLE_CATEGORY, CarDynamics


def reference_car_apply(dyn: CarDynamics, action: Any, dt: float) -> None:
    """One sub-step of the car model with pymunk impulses (the reference for ``car_velocity_update``)."""
    spec, body = dyn.spec, dyn.body
    throttle, steer_cmd = float(action[0]), float(action[1])
    c, s = math.cos(body.angle), math.sin(body.angle)
    delta = -steer_cmd * spec.max_steer
    px, py = body.position
    max_lat = spec.grip * spec.mass * GRAVITY * 0.5 * dt
    for offset, ang in ((spec.wheelbase / 2.0, delta), (-spec.wheelbase / 2.0, 0.0)):
        vx, vy = body.velocity
        w = body.angular_velocity
        ax_x, ax_y = px + offset * c, py + offset * s
        rx, ry = ax_x - px, ax_y - py
        pvx, pvy = vx - w * ry, vy + w * rx
        lat = (-math.sin(body.angle + ang), math.cos(body.angle + ang))
        j = float(np.clip(-(pvx * lat[0] + pvy * lat[1]) * spec.mass * 0.5, -max_lat, max_lat))
        body.apply_impulse_at_world_point((j * lat[0], j * lat[1]), (ax_x, ax_y))
    vx, vy = body.velocity
    v_f = vx * c + vy * s
    if throttle >= 0.0:
        f = throttle * spec.engine_force
    elif v_f > 0.3:
        f = throttle * spec.brake_force
    else:
        f = throttle * spec.reverse_force if v_f > -spec.max_reverse_speed else 0.0
    f -= spec.drag_coefficient * v_f * abs(v_f)
    if abs(v_f) > 0.05:
        f -= math.copysign(spec.rolling_resistance, v_f)
    impulse = f * dt
    if throttle < 0.0 and v_f > 0.3:
        impulse = max(impulse, -v_f * spec.mass)
    body.apply_impulse_at_world_point((impulse * c, impulse * s), (px, py))
    body.angular_velocity *= 1.0 - min(1.0, 0.5 * dt)


class _ReferenceMixin:
    def _cast(self, out: np.ndarray) -> None:
        env: Any = self
        b = env.world_body
        f = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ VEHICLE_CATEGORY)
        out[:] = reference_lidar(
            env.world.space, b.position[0], b.position[1], env._ray_heading(), env.ray_angles, LIDAR_RANGE, f
        )

    def _observe(self, advance_clock: bool = False) -> np.ndarray:  # the plain layout: no standstill slot
        env: Any = self
        n = env.config.n_checkpoints
        k = len(env.checkpoints)
        idx = np.minimum(np.arange(env._next_cp, env._next_cp + n), k - 1)
        rel = env.checkpoints[idx] - np.asarray(env._pos)
        c, s = env._frame()
        rot = np.array([[c, s], [-s, c]])
        cp = (rel @ rot.T).reshape(-1) / CHECKPOINT_SCALE
        v = rot @ np.asarray(env.world_body.velocity) / VELOCITY_SCALE
        lidar = np.zeros(len(env.ray_angles))
        if env.config.observation.lidar:
            self._cast(lidar)
            lidar = lidar / LIDAR_RANGE
        parts = [
            np.clip(cp, -CHECKPOINT_CLIP, CHECKPOINT_CLIP),
            np.clip(v, -VELOCITY_CLIP, VELOCITY_CLIP),
            lidar,
        ]
        obs = np.concatenate(parts).astype(np.float32)
        full = np.zeros(env.observation_space.shape, dtype=np.float32)
        full[: len(obs)] = obs
        env._observe_extra(full, len(obs))
        return full

    def _advance_checkpoints(self, prev: Any, pos: Any) -> int:
        env: Any = self
        lo = env._next_cp
        hi = min(len(env.checkpoints) - 1, lo + env.config.n_checkpoints)  # the goal is passed only at the goal
        a, b = np.asarray(prev), np.asarray(pos)
        d = b - a
        gained = 0
        for i in range(lo, hi):
            t = float(np.clip((env.checkpoints[i] - a) @ d / (d @ d), 0, 1)) if d @ d > 0 else 0.0
            if np.linalg.norm(a + t * d - env.checkpoints[i]) <= env.config.checkpoint_radius:
                gained = i + 1 - lo
        env._next_cp = lo + gained
        return gained


class ReferenceCarEnv(_ReferenceMixin, CarMazeEnv):
    """CarMazeEnv written the straightforward way."""

    def _make_vehicle(self, m: Any) -> None:
        super()._make_vehicle(m)
        dyn = self.dynamics
        assert isinstance(dyn, CarDynamics)
        dyn.apply = lambda action, dt: reference_car_apply(dyn, action, dt)  # type: ignore[method-assign]


class ReferenceDroneEnv(_ReferenceMixin, DroneMazeEnv):
    """DroneMazeEnv written the straightforward way (its dynamics are already one velocity update)."""
