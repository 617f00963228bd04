"""Agents to evaluate: the heuristic drivers by name, or Stable-Baselines3 models from ``.zip`` files.

An agent is anything with ``reset(env)`` (called after every ``env.reset``) and ``act(obs, env) -> action``: the
drivers of :mod:`demo_rl.drivers` are agents as they are. :func:`load_agent` turns an agent spec from the command
line into one:

* ``heuristic``: the scripted driver of the vehicle; ``heuristic-quantised``: the same with keyboard-like -1/0/+1
  actions;
* a path to an SB3 model zip (PPO): deterministic actions from ``model.predict``. The model's observation and
  action spaces must be the env's, else a :class:`~demo_rl.errors.ModelError` says why (a car model has 22
  observations, a drone model 35; other shapes or bounds mean another observation layout). A model trained
  with ``previous_action=True`` (24 and 37) is given its previous action by the agent, on the same envs, and one
  trained with ``standstill_time=True`` (one more) its standstill time, with the clock settings recorded in its
  zip (``demo_rl.policy.tag_observation``);
* a run folder of ``demo-rl pretrain`` or ``finetune``: its ``policy.zip`` or ``model.zip``;
* a path to an ensemble zip (``demo-rl ensemble``, :mod:`demo_rl.ensemble`): its members vote on every action,
  and it is checked and given its memory slots as one model;
* a residual model (``FinetuneConfig.residual``, :mod:`demo_rl.residual`): the heuristic driver and the model's
  correction drive together; the env must give the observations it was trained on.

Stable-Baselines3 (and torch) are imported only when a model is loaded.
"""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.drivers import make_driver
from demo_rl.envs.rollout import Agent, ModelAgent
from demo_rl.errors import ConfigError, ModelError
from demo_rl.policy import describe_clock, load_ppo, policy_file, standstill_clock
from demo_rl.residual import ResidualAgent, ResidualWrapper, residual_of

HEURISTIC_AGENTS = {"heuristic": False, "heuristic-quantised": True}
"""Agent names of the scripted drivers → whether their actions are quantised."""

_OBS_DIMS = {22 + k: "car" for k in range(4)} | {35 + k: "drone" for k in range(4)}
"""Observation sizes → vehicle, with the memory slots (previous action 2, standstill time 1) or without."""


def agent_label(spec: str) -> str:
    """A short name for an agent spec: the heuristic names as they are, a model file by its stem."""
    if spec in HEURISTIC_AGENTS:
        return spec
    p = Path(spec)
    return p.stem if p.suffix.lower() == ".zip" else p.name


def load_agent(spec: str, vehicle: str, env: gym.Env[Any, Any]) -> Agent:
    """The agent for ``spec`` ("heuristic", "heuristic-quantised", a model or ensemble ``.zip``, or a run folder),
    checked against ``env``.

    Raises:
        ConfigError: an unknown name that is not a file either.
        ModelError: a model that cannot be read or does not fit the env (other vehicle or observation layout).
    """
    if spec in HEURISTIC_AGENTS:
        return make_driver("heuristic", vehicle, env, quantise=HEURISTIC_AGENTS[spec])
    path = Path(spec)
    if path.suffix.lower() != ".zip" and not path.exists():
        known = ", ".join(HEURISTIC_AGENTS)
        raise ConfigError(f"unknown agent {spec!r}: not one of {known} nor a model .zip file")
    if path.is_dir():  # a pretrain or finetune run folder stands for its policy.zip or model.zip
        path = policy_file(path)
    model = _load_model(path)
    residual = residual_of(model)
    if residual is not None:  # the heuristic drives and the model corrects it; no memory slots are added
        check_spaces(
            model, ResidualWrapper(env, residual), vehicle, f"{path} (a residual of the {residual.base} driver)"
        )
        return ResidualAgent(model, residual)
    clock = standstill_clock(model)
    memory: dict[str, Any] = dict(_memory_the_env_lacks(model, env))
    if memory:
        if memory.get("standstill_time"):
            memory.update(clock)
        return ModelAgent(model, **memory)
    check_spaces(model, env, vehicle, str(path))
    u: Any = env.unwrapped
    env_clock = {name: float(getattr(u.config, name)) for name in clock}
    if u.config.standstill_time and env_clock != clock:
        raise ModelError(
            f"{path}: the model's standstill clock has {describe_clock(clock)}, the env's {describe_clock(env_clock)}"
        )
    return ModelAgent(model)


MEMORY_OPTIONS = ("previous_action", "standstill_time")
"""Observation slots that :class:`~demo_rl.envs.rollout.ModelAgent` can append itself (the env's order)."""


def _memory_the_env_lacks(model: Any, env: gym.Env[Any, Any]) -> dict[str, bool]:
    """The memory options (``MazeEnvConfig.previous_action``, ``standstill_time``) that the model was trained
    with and ``env`` does not append: ``{}`` when none, when the model fits no such layout, or when ``env``
    already appends one (the agent's slots would then come in another order than the env's)."""
    u: Any = env.unwrapped
    if any(getattr(u.config, name) for name in MEMORY_OPTIONS):
        return {}
    for subset in [[name] for name in MEMORY_OPTIONS] + [list(MEMORY_OPTIONS)]:
        wider = type(u)(config=dataclasses.replace(u.config, **dict.fromkeys(subset, True)))
        try:
            check_spaces(model, wider, u.vehicle, "")
        except ModelError:
            continue
        finally:
            wider.close()
        return dict.fromkeys(subset, True)
    return {}


def _load_model(path: Path) -> Any:
    if not path.is_file():
        raise ModelError(f"{path}: no such model file")
    if not zipfile.is_zipfile(path):
        raise ModelError(f"{path}: not a Stable-Baselines3 model (not a zip file)")
    from demo_rl.ensemble import PolicyEnsemble, is_ensemble_file

    if is_ensemble_file(path):
        return PolicyEnsemble.load(path)
    return load_ppo(path, str(path))


def check_spaces(model: Any, env: gym.Env[Any, Any], vehicle: str, where: str) -> None:
    """Raise :class:`ModelError` unless the model's observation and action spaces are ``env``'s."""
    ms, es = model.observation_space, env.observation_space
    assert isinstance(es, gym.spaces.Box)
    if getattr(ms, "shape", None) != es.shape:
        shape = getattr(ms, "shape", None)
        guess = _OBS_DIMS.get(int(np.prod(shape))) if shape else None
        hint = f" (a {guess} model)" if guess and guess != vehicle else ""
        raise ModelError(
            f"{where}: the model expects observations of shape {shape}{hint}, the {vehicle} env gives {es.shape}"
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
