"""The Agent protocol: what drives an env, one episode at a time.

Everything that drives — the heuristic drivers, the human model, the reference tracker, a trained model from its
card, an ensemble, a residual model — is an :class:`Agent`: ``reset(env)`` after every ``env.reset``, then
``act(obs, env)`` each step. It is structural (a :class:`typing.Protocol`): the drivers of :mod:`demo_rl.drivers`
are agents without importing this module.
"""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np


class Agent(Protocol):
    """Anything that drives: ``reset(env)`` after every ``env.reset``, then ``act(obs, env)`` each step."""

    def reset(self, env: gym.Env[Any, Any]) -> None: ...

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray: ...


__all__ = ["Agent"]
