"""Compiled (numba) hot paths of the env step: car tyre/drive model, checkpoint passing, observation."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def car_velocity_update(
    px: float,
    py: float,
    angle: float,
    vx: float,
    vy: float,
    w: float,
    throttle: float,
    steer: float,
    dt: float,
    mass: float,
    moment: float,
    params: np.ndarray,
) -> tuple[float, float, float]:
    """New (vx, vy, ω) after one sub-step of tyre impulses and drive/brake/drag for the car.

    ``params`` = [wheelbase, max_steer, grip, engine_force, brake_force, reverse_force, max_reverse_speed,
    drag_coefficient, rolling_resistance, gravity]. Impulses ``J`` at a point ``r`` from the centre change the
    velocity by ``J / m`` and the angular velocity by ``(r × J) / I``, exactly as pymunk's
    ``apply_impulse_at_world_point`` would.
    """
    wheelbase, max_steer, grip = params[0], params[1], params[2]
    engine, brake, reverse, max_rev = params[3], params[4], params[5], params[6]
    drag, rolling, gravity = params[7], params[8], params[9]
    c, s = math.cos(angle), math.sin(angle)
    delta = -steer * max_steer
    half = wheelbase * 0.5
    max_lat = grip * mass * gravity * 0.5 * dt
    m_axle = mass * 0.5
    for k in range(2):
        offset = half if k == 0 else -half
        ang = delta if k == 0 else 0.0
        rx, ry = offset * c, offset * s
        pvx, pvy = vx - w * ry, vy + w * rx
        la, lb = -math.sin(angle + ang), math.cos(angle + ang)
        v_lat = pvx * la + pvy * lb
        j = -v_lat * m_axle
        if j > max_lat:
            j = max_lat
        elif j < -max_lat:
            j = -max_lat
        jx, jy = j * la, j * lb
        vx += jx / mass
        vy += jy / mass
        w += (rx * jy - ry * jx) / moment
    v_f = vx * c + vy * s
    if throttle >= 0.0:
        f = throttle * engine
    elif v_f > 0.3:
        f = throttle * brake
    elif v_f > -max_rev:
        f = throttle * reverse
    else:
        f = 0.0
    f -= drag * v_f * abs(v_f)
    if abs(v_f) > 0.05:
        f -= rolling if v_f > 0 else -rolling
    impulse = f * dt
    if throttle < 0.0 and v_f > 0.3 and impulse < -v_f * mass:
        impulse = -v_f * mass  # brakes never push the car backwards within one sub-step
    vx += impulse * c / mass
    vy += impulse * s / mass
    w *= 1.0 - min(1.0, 0.5 * dt)
    return vx, vy, w


@numba.njit(cache=True, nogil=True)
def advance_checkpoints(
    checkpoints: np.ndarray,
    next_cp: int,
    window: int,
    radius: float,
    ax: float,
    ay: float,
    bx: float,
    by: float,
) -> int:
    """Index of the next checkpoint after the motion a→b: the furthest window checkpoint within ``radius``.

    The last checkpoint is the goal: it is passed only by reaching the goal radius (checked by the env), never by
    coming within ``radius`` of it — else a policy could collect every reward and park short of the goal.
    """
    k = checkpoints.shape[0]
    hi = min(k - 1, next_cp + window)
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    r2 = radius * radius
    new_next = next_cp
    for i in range(next_cp, hi):
        cx, cy = checkpoints[i, 0], checkpoints[i, 1]
        t = 0.0
        if dd > 0.0:
            t = ((cx - ax) * dx + (cy - ay) * dy) / dd
            t = min(1.0, max(0.0, t))
        qx, qy = ax + t * dx - cx, ay + t * dy - cy
        if qx * qx + qy * qy <= r2:
            new_next = i + 1
    return new_next


@numba.njit(cache=True, nogil=True)
def write_obs(
    obs: np.ndarray,
    checkpoints: np.ndarray,
    next_cp: int,
    n: int,
    px: float,
    py: float,
    c: float,
    s: float,
    vx: float,
    vy: float,
    cp_scale: float,
    cp_clip: float,
    v_scale: float,
    v_clip: float,
) -> None:
    """Fill the checkpoint and velocity slots of ``obs`` (frame rotation given by ``c, s``)."""
    k = checkpoints.shape[0]
    for j in range(n):
        i = min(next_cp + j, k - 1)
        rx, ry = checkpoints[i, 0] - px, checkpoints[i, 1] - py
        x = (rx * c + ry * s) / cp_scale
        y = (-rx * s + ry * c) / cp_scale
        obs[2 * j] = min(cp_clip, max(-cp_clip, x))
        obs[2 * j + 1] = min(cp_clip, max(-cp_clip, y))
    f = (vx * c + vy * s) / v_scale
    lat = (-vx * s + vy * c) / v_scale
    obs[2 * n] = min(v_clip, max(-v_clip, f))
    obs[2 * n + 1] = min(v_clip, max(-v_clip, lat))
