"""The one entry to agents: :func:`load_agent` turns an agent spec (a name or a model file) into an agent.

A spec is a name of :data:`~demo_rl.agents.named.NAMED_AGENTS` (``heuristic``, ``heuristic-quantised``,
``human-model``, ``reference``) or a model zip (``demo-rl pretrain`` / ``finetune``), an ensemble zip
(``demo-rl ensemble``) or a run folder (its ``policy.zip`` or ``model.zip``), read by
:func:`demo_rl.policies.ensemble.load_model` without unpickling and driven as its card says
(:func:`~demo_rl.agents.card.agent_for`). Stable-Baselines3 (and torch) are imported only when a model is loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from demo_rl.agents.base import Agent
from demo_rl.agents.card import agent_for
from demo_rl.agents.named import NAMED_AGENTS, named_agent
from demo_rl.errors import ConfigError


def load_agent(spec: str, vehicle: str, env: gym.Env[Any, Any]) -> Agent:
    """The agent for ``spec`` ("heuristic", "heuristic-quantised", "human-model", "reference", a model or ensemble
    ``.zip``, or a run folder), checked against ``env``.

    Raises:
        ConfigError: an unknown name that is not a file either.
        ModelError: a model that cannot be read or does not fit the env (other vehicle or observation).
    """
    if spec in NAMED_AGENTS:
        return named_agent(spec, vehicle, env)
    path = Path(spec)
    if path.suffix.lower() != ".zip" and not path.exists():
        known = ", ".join(NAMED_AGENTS)
        raise ConfigError(f"unknown agent {spec!r}: not one of {known} nor a model .zip file")
    from demo_rl.policies.ensemble import load_model  # deferred: SB3 and torch, only when a model is loaded

    model = load_model(path)
    return agent_for(model, vehicle, env, str(path))


def agent_label(spec: str) -> str:
    """A short name for an agent spec: the heuristic names as they are, a model file by its stem."""
    if spec in NAMED_AGENTS:
        return spec
    p = Path(spec)
    return p.stem if p.suffix.lower() == ".zip" else p.name


__all__ = ["agent_label", "load_agent"]
