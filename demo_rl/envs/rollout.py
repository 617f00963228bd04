"""Run one episode of an agent and keep what records, plots and videos need (the one rollout loop of demo-rl).

Every stage that drives an env to the end of an episode — evaluation, the learning-curve callback of
fine-tuning, pretraining's validation maps, ablation cells, benchmarks — goes through :func:`run_episode`
with an agent (:class:`demo_rl.agents.base.Agent`): a scripted driver or a trained model
(:class:`demo_rl.agents.model.ModelAgent`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.vehicles import DEFAULT_VEHICLE, vehicle_info

if TYPE_CHECKING:  # the protocol of the layer above, for the annotation only
    from demo_rl.agents.base import Agent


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
    if vehicle_info(vehicle).steered:
        return float(a[0])
    n = math.hypot(a[0], a[1])
    if n > 1.0:
        a = a / n
    speed = float(np.hypot(*velocity))
    return float(a @ velocity / speed) if speed > 1e-6 else float(n)


def run_episode(
    agent: Agent,
    env: gym.Env[Any, Any],
    seed: int,
    *,
    render: bool = False,
    on_frame: Callable[[gym.Env[Any, Any]], None] | None = None,
) -> Rollout:
    """Reset ``env`` with ``seed``, let ``agent`` drive until the episode ends, and return the :class:`Rollout`.

    Args:
        agent: the agent (reset after the env).
        env: the env (its map and options already set).
        seed: the ``env.reset`` seed.
        render: keep every :data:`VIDEO_EVERY`-th frame of ``env.render()`` (``render_mode="rgb_array"``).
        on_frame: called with the env after the reset, after every :data:`VIDEO_EVERY`-th step and after the
            last, e.g. to render a frame and stream it into a video file; nothing is kept.
    """
    u = env.unwrapped
    vehicle = str(getattr(u, "vehicle", DEFAULT_VEHICLE))
    obs, info = env.reset(seed=seed)
    agent.reset(env)
    state = u.vehicle_state()  # type: ignore[attr-defined]
    positions = [(state["x"], state["y"])]
    drive: list[float] = []
    frames: list[np.ndarray] = []
    if render:
        frames.append(np.asarray(env.render()))
    if on_frame is not None:
        on_frame(env)
    steps = 0
    done = False
    while not done:
        velocity = np.array(u.world_body.velocity, dtype=np.float64)  # type: ignore[attr-defined]
        action = agent.act(obs, env)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        done = bool(terminated or truncated)
        state = u.vehicle_state()  # type: ignore[attr-defined]
        positions.append((state["x"], state["y"]))
        drive.append(drive_signal(vehicle, action, velocity))
        if steps % VIDEO_EVERY == 0 or done:
            if render:
                frames.append(np.asarray(env.render()))
            if on_frame is not None:
                on_frame(env)
    return Rollout(info=dict(info), steps=steps, positions=np.array(positions), drive=np.array(drive), frames=frames)
