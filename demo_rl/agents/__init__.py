"""Agents: the Agent protocol and every adapter that drives an env — the one place that turns a name or a model
file into something with ``reset(env)`` and ``act(obs, env)``.

* :mod:`~demo_rl.agents.base`: the :class:`Agent` protocol;
* :mod:`~demo_rl.agents.model`: a trained model or an ensemble (:class:`ModelAgent`);
* :mod:`~demo_rl.agents.residual`: a residual model with its heuristic base (:class:`ResidualAgent`);
* :mod:`~demo_rl.agents.card`: the right adapter for a loaded model, from its card (:func:`agent_for`);
* :mod:`~demo_rl.agents.named`: the heuristic drivers, the human model and the reference tracker by name;
* :mod:`~demo_rl.agents.reference`: the reference tracker (:class:`ReferenceAgent`);
* :mod:`~demo_rl.agents.load`: :func:`load_agent` (the one entry) and :func:`agent_label`;
* :mod:`~demo_rl.agents.batched`: any agent as one that acts for a batch of envs (learnt models in one exact
  forward pass, drivers one env at a time);
* :mod:`~demo_rl.agents.spec` and :mod:`~demo_rl.agents.evaluator`: which episodes an evaluation runs, and the one
  batched evaluator that runs every evaluation of demo-rl.

Everything that drives an env (evaluate, pretraining validation, DAgger, fine-tuning curves and diagnostics,
record's pilot, watch and ghost, ablate, bench) takes its agents from here; the layers below (policies, drivers,
reference, envs) know nothing of it.
"""

from __future__ import annotations

from demo_rl.agents.base import Agent
from demo_rl.agents.card import agent_for, check_spaces, model_agent
from demo_rl.agents.load import agent_label, load_agent
from demo_rl.agents.model import ClockKeeper, ModelAgent
from demo_rl.agents.named import (
    HEURISTIC_AGENTS,
    HUMAN_MODEL_AGENT,
    NAMED_AGENTS,
    REFERENCE_AGENT,
    SCRIPTED_DRIVERS,
    named_agent,
    scripted_driver,
)
from demo_rl.agents.reference import ReferenceAgent
from demo_rl.agents.residual import ResidualAgent

__all__ = [
    "HEURISTIC_AGENTS",
    "HUMAN_MODEL_AGENT",
    "NAMED_AGENTS",
    "REFERENCE_AGENT",
    "SCRIPTED_DRIVERS",
    "Agent",
    "ClockKeeper",
    "ModelAgent",
    "ReferenceAgent",
    "ResidualAgent",
    "agent_for",
    "agent_label",
    "check_spaces",
    "load_agent",
    "model_agent",
    "named_agent",
    "scripted_driver",
]
