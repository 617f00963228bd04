"""Speed profiles along a path: the fastest speeds that respect a cap and the vehicle's acceleration limits.

The classic two-pass construction: a forward pass limits each speed by what the vehicle can reach from the
previous point (``v² ≤ v_prev² + 2·a(v_prev)·ds``), a backward pass by what it can still brake down from
(``v² ≤ v_next² + 2·d(v_next)·ds``), so the vehicle brakes before a turn, not in it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from demo_rl.geometry import FloatArray

Limit = Callable[[float, int], float]
"""``limit(v, i)``: the acceleration (or deceleration) available at speed ``v`` (m/s) at point ``i`` (m/s²)."""


def speed_profile(s: FloatArray, cap: FloatArray, accel: Limit, decel: Limit, v_start: float) -> FloatArray:
    """The speed (m/s) at each arc length ``s`` under ``cap``, reachable from ``v_start`` and brakeable.

    Args:
        s: ``(N,)`` increasing arc lengths (m).
        cap: ``(N,)`` speed caps (m/s), e.g. from the curvature.
        accel: forward acceleration available (m/s², ≥ 0).
        decel: braking deceleration available (m/s², > 0).
        v_start: the speed at ``s[0]`` (m/s); the profile may start below the cap.

    Returns:
        ``(N,)`` speeds, never above ``cap`` except at the start if ``v_start`` is higher.
    """
    n = len(s)
    v = np.minimum(np.asarray(cap, dtype=np.float64), np.inf)
    if n == 0:
        return v
    v[0] = min(v[0], max(v_start, 0.0))
    for i in range(1, n):
        ds = s[i] - s[i - 1]
        reach = math.sqrt(max(v[i - 1] ** 2 + 2.0 * max(accel(v[i - 1], i - 1), 0.0) * ds, 0.0))
        v[i] = min(v[i], reach)
    for i in range(n - 2, -1, -1):
        ds = s[i + 1] - s[i]
        reach = math.sqrt(v[i + 1] ** 2 + 2.0 * max(decel(v[i + 1], i + 1), 1e-6) * ds)
        v[i] = min(v[i], reach)
    return v


def curvature_cap(curvature: FloatArray, lateral_accel: float, v_max: float, window: int = 2) -> FloatArray:
    """Speed cap ``sqrt(a_lat / |κ|)`` using the largest ``|κ|`` within ``window`` points either side."""
    k = np.abs(np.asarray(curvature, dtype=np.float64))
    if window > 0 and len(k) > 1:
        padded = np.pad(k, window, mode="edge")
        k = np.max(np.lib.stride_tricks.sliding_window_view(padded, 2 * window + 1), axis=1)
    return np.minimum(v_max, np.sqrt(lateral_accel / np.maximum(k, 1e-9)))
