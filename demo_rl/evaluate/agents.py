"""Agents to evaluate: the heuristic drivers by name, or trained models from their zips.

An agent is anything with ``reset(env)`` (called after every ``env.reset``) and ``act(obs, env) -> action``: the
drivers of :mod:`demo_rl.drivers` are agents as they are. :func:`load_agent` turns an agent spec from the command
line into one:

* ``heuristic``: the scripted driver of the vehicle; ``heuristic-quantised``: the same with keyboard-like -1/0/+1
  actions; ``human-model``: the quantised driver with a person's imperfections, at its default settings
  (:mod:`demo_rl.drivers.human`); ``reference``: the tracking controller on the map's reference trajectory
  (:mod:`demo_rl.reference`, built and cached at its first episode on a map);
* a model zip (``demo-rl pretrain`` / ``finetune``), an ensemble zip (``demo-rl ensemble``) or a run folder (its
  ``policy.zip`` or ``model.zip``), read by :func:`demo_rl.policies.ensemble.load_model` without unpickling. Its
  model card says what it needs: the vehicle (a car model refuses the drone), the observation (a model trained
  with the standstill clock gets it counted by :class:`ModelAgent` when the env does not append it) and, for a
  residual model, the heuristic driver it corrects (:class:`ResidualAgent`).

Stable-Baselines3 (and torch) are imported only when a model is loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.agents.batched import ExactForward, ModelBatch, ResidualBatch
from demo_rl.drivers import make_driver
from demo_rl.envs.config import ObservationConfig, StandstillClock
from demo_rl.envs.rollout import Agent
from demo_rl.errors import ConfigError, ModelError
from demo_rl.policies.card import ModelCard, check_card_fits
from demo_rl.policies.residual import ResidualConfig, ResidualWrapper, combine, driver_for

HEURISTIC_AGENTS = {"heuristic": False, "heuristic-quantised": True}
"""Agent names of the scripted drivers → whether their actions are quantised."""
REFERENCE_AGENT = "reference"
"""The agent name of the reference tracker."""
HUMAN_MODEL_AGENT = "human-model"
"""The agent name of the human model (:class:`demo_rl.drivers.human.HumanModelDriver`, default settings)."""
NAMED_AGENTS = (*HEURISTIC_AGENTS, HUMAN_MODEL_AGENT, REFERENCE_AGENT)
"""The agent specs that are names, not model files."""


class _ClockKeeper:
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
        self._clock = _ClockKeeper(clock)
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
        return ModelBatch(self.model, lambda: _ClockKeeper(self.clock_settings))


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
        self._clock = _ClockKeeper(clock)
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
        return ResidualBatch(self.model, self.cfg, lambda: _ClockKeeper(self._clock.settings))

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """The base action plus the model's deterministic correction."""
        assert self._driver is not None, "reset(env) first"
        base = np.asarray(self._driver.act(obs, env), dtype=np.float32).reshape(-1)
        residual = self._policy.act(np.concatenate([self._clock(np.asarray(obs, dtype=np.float32)), base]), env)
        return combine(base, residual, self.cfg.scale)


def agent_label(spec: str) -> str:
    """A short name for an agent spec: the heuristic names as they are, a model file by its stem."""
    if spec in NAMED_AGENTS:
        return spec
    p = Path(spec)
    return p.stem if p.suffix.lower() == ".zip" else p.name


def load_agent(spec: str, vehicle: str, env: gym.Env[Any, Any]) -> Agent:
    """The agent for ``spec`` ("heuristic", "heuristic-quantised", "human-model", "reference", a model or ensemble
    ``.zip``, or a run folder), checked against ``env``.

    Raises:
        ConfigError: an unknown name that is not a file either.
        ModelError: a model that cannot be read or does not fit the env (other vehicle or observation).
    """
    if spec in HEURISTIC_AGENTS:
        return make_driver("heuristic", vehicle, env, quantise=HEURISTIC_AGENTS[spec])
    if spec == HUMAN_MODEL_AGENT:
        return make_driver(HUMAN_MODEL_AGENT, vehicle, env)
    if spec == REFERENCE_AGENT:
        from demo_rl.reference.tracker import ReferenceAgent

        return ReferenceAgent(vehicle)
    path = Path(spec)
    if path.suffix.lower() != ".zip" and not path.exists():
        known = ", ".join(NAMED_AGENTS)
        raise ConfigError(f"unknown agent {spec!r}: not one of {known} nor a model .zip file")
    from demo_rl.policies.ensemble import load_model

    model = load_model(path)
    return agent_for(model, vehicle, env, str(path))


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
    if card.residual.enabled:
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
    if cfg is not None and cfg.enabled:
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
