"""What drives an env (the :class:`Agent` protocol) and what an episode produced (:class:`Rollout`).

Episodes run in one place, the batched evaluator (:mod:`demo_rl.agents.evaluator`): every stage that drives an
env to the end of an episode — evaluation, the learning-curve callback of fine-tuning, pretraining's validation
maps, ablation cells, benchmarks, the reference's check — goes through it (one episode:
:func:`demo_rl.agents.evaluator.run_episode`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from demo_rl.geometry import FloatArray


class Agent(Protocol):
    """Anything that drives: ``reset(env)`` after every ``env.reset``, then ``act(obs, env)`` each step."""

    def reset(self, env: gym.Env[Any, Any]) -> None: ...

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray: ...


VIDEO_EVERY = 2
"""Keep every this many rendered frames (10 frames per second at the 20 Hz control rate)."""


@dataclass
class Rollout:
    """What one episode produced.

    Attributes:
        info: the env's last info dict.
        steps: env steps taken.
        positions: ``(T + 1, 2)`` vehicle positions, start first.
        drive: ``(T,)`` per step, > 0 accelerating, < 0 braking (car: the throttle; drone: the commanded
            acceleration along the velocity), 0 coasting.
        frames: rendered RGB frames (only when asked for).
    """

    info: dict[str, Any]
    steps: int
    positions: FloatArray
    drive: FloatArray
    frames: list[np.ndarray] = field(default_factory=list)


def drive_signal(vehicle: str, action: np.ndarray, velocity: FloatArray) -> float:
    """How much a step accelerates (> 0) or brakes (< 0): the car's throttle, the drone's thrust along its motion."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
    if vehicle == "car":
        return float(a[0])
    n = math.hypot(a[0], a[1])
    if n > 1.0:
        a = a / n
    speed = float(np.hypot(*velocity))
    return float(a @ velocity / speed) if speed > 1e-6 else float(n)
