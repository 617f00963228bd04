"""The one episode loop (:func:`run_batch`: episodes side by side, a :class:`BatchAgent` acting for all of them)
and what an episode produced (:class:`Rollout`); the single-env :class:`~demo_rl.agents.base.Agent` protocol lives in
:mod:`demo_rl.agents.base`.

Episodes run in one place, the batched evaluator (:mod:`demo_rl.agents.evaluator`): every stage that drives an
env to the end of an episode — evaluation, the learning-curve callback of fine-tuning, pretraining's validation
maps, ablation cells, benchmarks, the reference's check — goes through it (one episode:
:func:`demo_rl.agents.evaluator.run_episode`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import gymnasium as gym
import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.vehicles import vehicle_info

if TYPE_CHECKING:  # the protocol of the layer above, for the annotation only
    from demo_rl.agents.base import Agent


class BatchAgent(Protocol):
    """Drives a batch of envs: ``reset(slot, env, seed)`` after episode ``slot``'s ``env.reset(seed=seed)``, then
    ``act(slots, obs, envs)`` each step with the live episodes' observations and envs, one action each
    (:mod:`demo_rl.agents.batched` makes one of any agent)."""

    def reset(self, slot: int, env: gym.Env[Any, Any], seed: int) -> None: ...

    def act(
        self, slots: Sequence[int], obs: Sequence[np.ndarray], envs: Sequence[gym.Env[Any, Any]]
    ) -> list[np.ndarray]: ...


FrameHook = Callable[[gym.Env[Any, Any]], None]
"""Called with an episode's env after its reset, every :data:`VIDEO_EVERY`-th step and after its last (a video)."""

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


def run_batch(
    agent: BatchAgent,
    envs: Sequence[gym.Env[Any, Any]],
    seeds: Sequence[int],
    *,
    trace: Sequence[bool] | None = None,
    on_frame: Sequence[FrameHook | None] | None = None,
    on_done: Callable[[int, Rollout], None] | None = None,
) -> list[Rollout]:
    """Reset ``envs[i]`` with ``seeds[i]`` and drive them all side by side to the ends of their episodes.

    Args:
        agent: acts once per step for every live episode.
        trace: per episode, keep its positions and drive signal (plots); default none (empty arrays).
        on_frame: per episode, a hook for video frames (see :data:`FrameHook`).
        on_done: called with an episode's index and rollout as it ends.

    Returns:
        One :class:`~demo_rl.envs.rollout.Rollout` per env, in order.
    """
    n = len(envs)
    keep = list(trace) if trace is not None else [False] * n
    hooks = list(on_frame) if on_frame is not None else [None] * n
    obs: list[np.ndarray] = []
    infos: list[dict[str, Any]] = []
    positions: list[list[tuple[float, float]]] = [[] for _ in range(n)]
    drive: list[list[float]] = [[] for _ in range(n)]
    steps = [0] * n
    for i, (env, seed) in enumerate(zip(envs, seeds, strict=True)):
        o, info = env.reset(seed=int(seed))
        agent.reset(i, env, int(seed))
        obs.append(o)
        infos.append(info)
        if keep[i]:
            positions[i].append(_position(env))
        hook = hooks[i]
        if hook is not None:
            hook(env)
    rolls: list[Rollout | None] = [None] * n
    live = list(range(n))
    while live:
        live_envs = [envs[i] for i in live]
        velocity = {i: np.array(envs[i].unwrapped.world_body.velocity, dtype=np.float64) for i in live if keep[i]}  # type: ignore[attr-defined]
        actions = agent.act(live, [obs[i] for i in live], live_envs)
        still = []
        for i, env, action in zip(live, live_envs, actions, strict=True):
            obs[i], _, terminated, truncated, infos[i] = env.step(action)
            steps[i] += 1
            done = bool(terminated or truncated)
            if keep[i]:
                positions[i].append(_position(env))
                drive[i].append(drive_signal(str(env.unwrapped.vehicle), action, velocity[i]))  # type: ignore[attr-defined]
            hook = hooks[i]
            if hook is not None and (steps[i] % VIDEO_EVERY == 0 or done):
                hook(env)
            if not done:
                still.append(i)
                continue
            roll = Rollout(
                info=dict(infos[i]),
                steps=steps[i],
                positions=np.array(positions[i], dtype=np.float64).reshape(-1, 2),
                drive=np.array(drive[i], dtype=np.float64),
            )
            rolls[i] = roll
            if on_done is not None:
                on_done(i, roll)
        live = still
    return [r for r in rolls if r is not None]


def _position(env: gym.Env[Any, Any]) -> tuple[float, float]:
    state = env.unwrapped.vehicle_state()  # type: ignore[attr-defined]
    return (state["x"], state["y"])


class _Single:
    """One agent as the batch agent of a batch of one."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent

    def reset(self, slot: int, env: gym.Env[Any, Any], seed: int) -> None:
        self.agent.reset(env)

    def act(
        self, slots: Sequence[int], obs: Sequence[np.ndarray], envs: Sequence[gym.Env[Any, Any]]
    ) -> list[np.ndarray]:
        return [self.agent.act(obs[0], envs[0])]


def run_episode(
    agent: Agent,
    env: gym.Env[Any, Any],
    seed: int,
    *,
    trace: bool = True,
    on_frame: FrameHook | None = None,
) -> Rollout:
    """One episode of ``agent`` (which drives itself) on ``env`` reset with ``seed``: :func:`run_batch` with a
    batch of one.

    Args:
        trace: keep the positions and the drive signal (plots).
        on_frame: see :data:`FrameHook`.
    """
    return run_batch(_Single(agent), [env], [seed], trace=[trace], on_frame=[on_frame])[0]
