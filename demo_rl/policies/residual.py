"""Residual policies: a network that corrects the heuristic driver instead of replacing it.

Residual policy learning (Silver et al. 2018, "Residual Policy Learning"; Johannink et al. 2019, "Residual
Reinforcement Learning for Robot Control") trains a policy whose action is *added* to a base controller's. Here
the base is demo-rl's heuristic driver (:mod:`demo_rl.drivers`), which finishes every built-in map and all the
validation maps without a crash, and the network learns where to drive differently. With
``FinetuneConfig.residual.base = "heuristic"``:

* the action the env receives is ``clip(a_base + scale · clip(a_policy, -1, 1), -1, 1)``;
* the policy observes the env's observation followed by ``a_base`` (2 numbers in [-1, 1]), so it knows what it
  corrects;
* a fresh SB3 policy's mean action is near 0 (its action layer starts with gain 0.01), so training starts from
  the heuristic's driving plus exploration noise of ``scale × std``.

The driver runs at every step, with what it reads from the env (``demo_rl.drivers.base``): the planned route,
the map, the vehicle's state and the lidar. A residual agent is therefore not a network alone: it needs the
driver, and evaluation runs both (:class:`~demo_rl.agents.residual.ResidualAgent`, which ``demo-rl evaluate``
builds from the setting recorded in the model's card, :mod:`demo_rl.policies.card`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import numpy as np

from demo_rl.errors import ConfigError

if TYPE_CHECKING:  # the protocol of the agents layer, for annotations only
    from demo_rl.agents.base import Agent

MAX_SCALE = 2.0
"""The largest ``scale``: at 2 the residual can turn any base action into any other."""


@dataclass(frozen=True)
class ResidualConfig:
    """Learn a correction of a base controller's actions (module docstring)."""

    base: Literal["none", "heuristic", "init"] = "none"
    """``none``: the policy's action is the action (the default); ``heuristic``: it is added to the heuristic
    driver's (the vehicle's default driver settings, as ``demo-rl evaluate --agent heuristic`` drives); ``init``:
    it is added to the frozen ``--init`` policy's deterministic action, computed inside the model
    (:mod:`demo_rl.policies.frozen_base`; fine-tuning then cannot unlearn its clone). ``init`` needs ``--init``."""
    scale: float = 0.5
    """The policy's clipped action times this is the correction (0 < scale ≤ 2; over an ``init`` base the
    correction is ``scale · tanh(·)``, so within ±scale, and the exploration noise is the policy's std). Exploration
    over the heuristic adds noise of
    ``scale × std`` to the driver's actions: under Gaussian noise of std 0.1 the heuristic car still finished every
    built-in map, 2.7–6.6 % slower, with one crash on B; at 0.2 it crashed 3 times on B and took 40 % longer there.
    The drone lost 0.5–1.2 % at 0.1 and up to 11 % at 0.4, without a crash (``docs/experiments.md``)."""

    def __post_init__(self) -> None:
        if self.base not in ("none", "heuristic", "init"):
            raise ConfigError(f"residual.base must be 'none', 'heuristic' or 'init', got {self.base!r}")
        if not (math.isfinite(self.scale) and 0 < self.scale <= MAX_SCALE):
            raise ConfigError(f"residual.scale must be in (0, {MAX_SCALE:g}], got {self.scale}")

    @property
    def enabled(self) -> bool:
        """Whether there is a base controller."""
        return self.base != "none"

    @property
    def drives(self) -> bool:
        """Whether the base is a driver outside the model (``heuristic``): the policy then observes the base action
        and the env is wrapped (:class:`ResidualWrapper`); an ``init`` base lives inside the model."""
        return self.base == "heuristic"


def describe_residual(cfg: ResidualConfig | None) -> str:
    """``a residual of the heuristic driver at scale 0.5`` or ``an ordinary policy``: for error messages."""
    if cfg is None or not cfg.enabled:
        return "an ordinary policy"
    if cfg.base == "init":
        return f"a residual over its frozen start policy at scale {cfg.scale:g}"
    return f"a residual of the {cfg.base} driver at scale {cfg.scale:g}"


def residual_observation_space(obs_space: gym.spaces.Box, action_space: gym.spaces.Box) -> gym.spaces.Box:
    """The env's observation space followed by the base action's bounds."""
    low = np.concatenate([obs_space.low, action_space.low]).astype(np.float32)
    high = np.concatenate([obs_space.high, action_space.high]).astype(np.float32)
    return gym.spaces.Box(low=low, high=high, dtype=np.float32)


def combine(base: np.ndarray, residual: np.ndarray, scale: float) -> np.ndarray:
    """``clip(base + scale · clip(residual, -1, 1), -1, 1)``, as float32. A non-finite residual stays non-finite,
    so the env rejects it as it rejects any non-finite action."""
    r = np.asarray(residual, dtype=np.float32).reshape(base.shape)
    if not np.all(np.isfinite(r)):
        return r
    return np.clip(base + scale * np.clip(r, -1.0, 1.0), -1.0, 1.0).astype(np.float32)


def driver_for(env: gym.Env[Any, Any], base: str) -> Agent:
    """The base controller ``base`` of a residual policy, for ``env``'s vehicle."""
    from demo_rl.drivers import make_driver

    return make_driver(base, str(env.unwrapped.vehicle), env)  # type: ignore[attr-defined]


class ResidualWrapper(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Training env of a residual policy: the heuristic drives, the wrapped policy's action corrects it.

    Observations gain the base action (:func:`residual_observation_space`); :meth:`step` takes the correction.
    ``info["base_action"]`` is the base action the step added the correction to.

    Args:
        env: a maze env (possibly wrapped).
        cfg: the residual setting (``cfg.enabled`` must be true).
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], cfg: ResidualConfig) -> None:
        if not cfg.drives:
            raise ConfigError("ResidualWrapper needs a driver base (residual.base: heuristic)")
        super().__init__(env)
        self.cfg = cfg
        assert isinstance(env.observation_space, gym.spaces.Box) and isinstance(env.action_space, gym.spaces.Box)
        self.observation_space = residual_observation_space(env.observation_space, env.action_space)
        self.driver = driver_for(env, cfg.base)
        self._base = np.zeros(env.action_space.shape, dtype=np.float32)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        self._base = np.asarray(self.driver.act(obs, self.env), dtype=np.float32).reshape(self._base.shape)
        return np.concatenate([np.asarray(obs, dtype=np.float32), self._base])

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.driver.reset(self.env)
        return self._observe(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        base = self._base  # _observe rebinds it to the next step's action, never writes into it
        obs, r, te, tr, info = self.env.step(combine(base, action, self.cfg.scale))
        info["base_action"] = base
        return self._observe(obs), float(r), te, tr, info


__all__ = [
    "ResidualConfig",
    "ResidualWrapper",
    "combine",
    "describe_residual",
    "driver_for",
    "residual_observation_space",
]
