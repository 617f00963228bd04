"""Opening what an agent at the wheel needs: the pilot, ``watch``'s ghost and heuristic reference, the keys.

Agents are loaded by :func:`demo_rl.agents.load_agent` (the heuristic drivers by name, models from
their card and weights, never unpickled), before any server starts, so a bad model (another vehicle, a
corrupt file) is one line and nothing is left behind.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium

from demo_rl.agents import agent_label, load_agent
from demo_rl.envs.registration import ENV_IDS, env_class
from demo_rl.keymap import SHORTCUTS
from demo_rl.record.config import RecorderConfig
from demo_rl.record.ghost import Ghost, ReferenceTimes
from demo_rl.record.pilot import ASSIST_SHORTCUTS, WATCH_SHORTCUTS, AgentPilot, AssistPilot, Pilot

REFERENCE_AGENT = "heuristic"
"""The agent whose time on each map ``watch`` shows beside the watched one's."""


def make_pilot(cfg: RecorderConfig, env: Any) -> Pilot:
    """Who drives a session of ``cfg`` on ``env``.

    Raises:
        ConfigError: An unknown agent name.
        ModelError: A model that cannot be read or is for another vehicle or observation.
    """
    if cfg.agent is None:
        return Pilot()
    agent = load_agent(cfg.agent, cfg.vehicle, env)
    label = agent_label(cfg.agent)
    if cfg.mode == "watch":
        return AgentPilot(agent, label)
    return AssistPilot(agent, label, round(cfg.handback_s / float(env.unwrapped.control_dt)))


def make_ghost(cfg: RecorderConfig, map_spec: Any) -> Ghost | None:
    """``watch``'s ghost: its own env and agent (``None`` without ``--ghost``).

    Raises:
        ConfigError: An unknown agent name.
        ModelError: A model that cannot be read or does not fit the vehicle.
    """
    if cfg.ghost is None:
        return None
    env = gymnasium.make(ENV_IDS[cfg.vehicle], map=map_spec, difficulty=cfg.difficulty)
    try:
        agent = load_agent(cfg.ghost, cfg.vehicle, env)
    except BaseException:
        env.close()
        raise
    return Ghost(env, agent, agent_label(cfg.ghost))


def make_reference(cfg: RecorderConfig) -> ReferenceTimes | None:
    """The heuristic's times per map, for ``watch`` (``None`` in the other modes)."""
    if cfg.mode != "watch":
        return None
    return ReferenceTimes(
        lambda: env_class(cfg.vehicle)(map=None), lambda env: load_agent(REFERENCE_AGENT, cfg.vehicle, env)
    )


def shortcuts_for(cfg: RecorderConfig) -> Mapping[str, str]:
    """The page's one-shot keys of the session's mode."""
    return {"watch": WATCH_SHORTCUTS, "assist": ASSIST_SHORTCUTS}.get(cfg.mode, SHORTCUTS)


__all__ = ["REFERENCE_AGENT", "make_ghost", "make_pilot", "make_reference", "shortcuts_for"]
