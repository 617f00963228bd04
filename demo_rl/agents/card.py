"""The agent for a loaded model, from its model card: checked against the env, with the clock or the residual base
the card asks for.

The card (:mod:`demo_rl.policies.card`) says what the model needs: the vehicle (a car model refuses the drone), the
observation (a model trained with the standstill clock gets it counted by :class:`~demo_rl.agents.model.ModelAgent`
when the env does not append it) and, for a residual model, the heuristic driver it corrects
(:class:`~demo_rl.agents.residual.ResidualAgent`). A residual over its frozen start policy holds its base inside
the network (:mod:`demo_rl.policies.frozen_base`) and drives as any model.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.agents.base import Agent
from demo_rl.agents.model import ModelAgent
from demo_rl.agents.residual import ResidualAgent
from demo_rl.envs.config import ObservationConfig
from demo_rl.errors import ModelError
from demo_rl.policies.card import ModelCard, check_card_fits
from demo_rl.policies.residual import ResidualConfig, ResidualWrapper


def agent_for(model: Any, vehicle: str, env: gym.Env[Any, Any], where: str) -> Agent:
    """The agent that drives the loaded ``model`` (anything with a ``card``) on ``env``, checked against it.

    Raises:
        ModelError: the model's card does not fit ``env``.
    """
    card: ModelCard = model.card
    u: Any = env.unwrapped
    env_obs: ObservationConfig = u.config.observation
    check_card_fits(card, where, vehicle=vehicle)
    clock: tuple[float, float] | None = None
    if card.observation != env_obs:
        without_clock = ObservationConfig(lidar=card.observation.lidar)
        if card.observation.standstill_time and not env_obs.standstill_time and without_clock == env_obs:
            clock = (card.observation.standstill_hold, card.observation.standstill_scale)
        else:
            check_card_fits(card, where, vehicle=vehicle, observation=env_obs)  # raises, naming the difference
    if card.residual.drives:
        if clock is None:
            check_spaces(model, ResidualWrapper(env, card.residual), vehicle, f"{where} ({card.describe()})")
        return ResidualAgent(model, card.residual, clock)
    if clock is None:
        check_spaces(model, env, vehicle, where)
    return ModelAgent(model, clock)


def model_agent(model: Any, residual: ResidualConfig | None = None) -> Agent:
    """The agent that drives ``model`` on an env of its own observation: a :class:`ResidualAgent` for a residual
    model (its card says so, or ``residual`` for a model in training), else a :class:`ModelAgent`."""
    card: ModelCard | None = getattr(model, "card", None)
    cfg = residual if residual is not None else (card.residual if card is not None else None)
    if cfg is not None and cfg.drives:
        return ResidualAgent(model, cfg)
    return ModelAgent(model)


def check_spaces(model: Any, env: gym.Env[Any, Any], vehicle: str, where: str) -> None:
    """Raise :class:`ModelError` unless the model's observation and action spaces are ``env``'s."""
    ms, es = model.observation_space, env.observation_space
    assert isinstance(es, gym.spaces.Box)
    if getattr(ms, "shape", None) != es.shape:
        raise ModelError(
            f"{where}: the model expects observations of shape {getattr(ms, 'shape', None)}, the {vehicle} env "
            f"gives {es.shape}"
        )
    if not (isinstance(ms, gym.spaces.Box) and np.allclose(ms.low, es.low) and np.allclose(ms.high, es.high)):
        raise ModelError(
            f"{where}: the model's observation bounds differ from the {vehicle} env's (another observation layout)"
        )
    ma = model.action_space
    if getattr(ma, "shape", None) != env.action_space.shape:
        raise ModelError(
            f"{where}: the model's actions have shape {getattr(ma, 'shape', None)}, "
            f"the env expects {env.action_space.shape}"
        )


__all__ = ["agent_for", "check_spaces", "model_agent"]
