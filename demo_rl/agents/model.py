"""A trained policy as an agent: :class:`ModelAgent` drives anything with ``predict(obs, deterministic=True)``.

A loaded model zip (:func:`demo_rl.policies.loader.load_model`, never unpickled), an ensemble of them
(:mod:`demo_rl.policies.ensemble`: it predicts like one model) or an SB3 policy being trained. A model trained
with the standstill clock gets it counted here (:class:`ClockKeeper`) when the env does not append it. Residual
models drive with their heuristic base (:mod:`demo_rl.agents.residual`); which adapter a model needs is read from
its card (:mod:`demo_rl.agents.card`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.agents.batched import ExactForward, ModelBatch
from demo_rl.envs.config import StandstillClock


class ClockKeeper:
    """Appends the standstill clock to observations of an env that does not give it, counted from the
    observations' velocities as the env counts it (``clock``: ``(standstill_hold, standstill_scale)``; None: the
    observations pass unchanged)."""

    def __init__(self, clock: tuple[float, float] | None) -> None:
        self.settings = clock
        self._clock: StandstillClock | None = None
        self._started = False
        self._velocity = slice(0, 0)

    def reset(self, env: gym.Env[Any, Any]) -> None:
        self._started = False
        if self.settings is not None:
            u: Any = env.unwrapped
            field = next(f for f in u.observation_layout if f.name == "velocity")
            self._velocity = slice(field.start, field.stop)
            self._clock = StandstillClock(float(u.control_dt), *self.settings)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self._clock is not None:
            obs = np.asarray(obs, dtype=np.float32)
            if self._started:  # the first observation after a reset starts the count at 0, as the env's
                self._clock.advance(obs[self._velocity])
            obs = np.concatenate([obs, np.array([self._clock.value], dtype=np.float32)])
        self._started = True
        return obs


class ModelAgent:
    """A trained policy acting deterministically.

    Args:
        model: anything with ``predict(obs, deterministic=True)`` and an ``action_space``: a loaded model
            (:class:`~demo_rl.policies.loader.LoadedPolicy`), an ensemble, or an SB3 policy being trained.
        clock: ``(standstill_hold, standstill_scale)`` to append the standstill time to each observation,
            counted from the observations' velocities as the env counts it: for a model trained with the clock
            driving an env without it. None: observations go to the model as they are.
    """

    def __init__(self, model: Any, clock: tuple[float, float] | None = None) -> None:
        self.model = model
        self.clock_settings = clock
        self._clock = ClockKeeper(clock)
        self._forward: ExactForward | None = None

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Restart the standstill count (the policies are otherwise feed-forward) and copy the model's current
        weights for the exact forward pass."""
        self._clock.reset(env)
        self._forward = ExactForward(self.model)

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """The model's deterministic action for ``obs``: the exact forward pass of one observation, bitwise what
        the batched evaluator gives (:class:`~demo_rl.agents.batched.ExactForward`)."""
        if self._forward is None:
            self._forward = ExactForward(self.model)
        x = np.asarray(self._clock(obs), dtype=np.float32)
        return self._forward(x[None])[0]

    def batched(self) -> ModelBatch:
        """This agent for a batch of envs: one forward pass per step (a copy of the model's current weights)."""
        return ModelBatch(self.model, lambda: ClockKeeper(self.clock_settings))


__all__ = ["ClockKeeper", "ModelAgent"]
