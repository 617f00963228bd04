"""A residual model as an agent: its heuristic base driver and the model's correction together.

The model was trained on :class:`~demo_rl.policies.residual.ResidualWrapper` envs (:mod:`demo_rl.policies.residual`);
:class:`ResidualAgent` drives an env without the wrapper, as ``demo-rl evaluate`` does from the model's card.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.agents.base import Agent
from demo_rl.agents.batched import ResidualBatch
from demo_rl.agents.model import ClockKeeper, ModelAgent
from demo_rl.policies.residual import ResidualConfig, combine, driver_for


class ResidualAgent:
    """A residual model driving an env without :class:`~demo_rl.policies.residual.ResidualWrapper`: the driver
    and the model together.

    Args:
        model: a model trained on ``ResidualWrapper`` envs (``predict(obs, deterministic=True)``).
        cfg: its residual setting (its card's ``residual``).
        clock: as :class:`ModelAgent`'s, for a model trained with the clock on an env without it (the clock goes
            before the driver's action, where ``ResidualWrapper`` puts the env's).
    """

    def __init__(self, model: Any, cfg: ResidualConfig, clock: tuple[float, float] | None = None) -> None:
        self.model = model
        self.cfg = cfg
        self._policy = ModelAgent(model)
        self._clock = ClockKeeper(clock)
        self._driver: Agent | None = None

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Start the driver on the new episode (built at the first one, for that env's vehicle)."""
        if self._driver is None:
            self._driver = driver_for(env, self.cfg.base)
        self._driver.reset(env)
        self._policy.reset(env)
        self._clock.reset(env)

    def batched(self) -> ResidualBatch:
        """This agent for a batch of envs: the drivers per env, one forward pass for the corrections."""
        return ResidualBatch(self.model, self.cfg, lambda: ClockKeeper(self._clock.settings))

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """The base action plus the model's deterministic correction."""
        assert self._driver is not None, "reset(env) first"
        base = np.asarray(self._driver.act(obs, env), dtype=np.float32).reshape(-1)
        residual = self._policy.act(np.concatenate([self._clock(np.asarray(obs, dtype=np.float32)), base]), env)
        return combine(base, residual, self.cfg.scale)


__all__ = ["ResidualAgent"]
