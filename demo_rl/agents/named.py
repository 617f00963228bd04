"""The agents that are names, not model files: the heuristic drivers, the human model and the reference tracker.

* ``heuristic``: the scripted driver of the vehicle (:mod:`demo_rl.drivers`); ``heuristic-quantised``: the same with
  keyboard-like -1/0/+1 actions;
* ``human-model``: the quantised driver with a person's imperfections, at its default settings
  (:mod:`demo_rl.drivers.human`);
* ``reference``: the tracking controller on the map's reference trajectory (:mod:`demo_rl.agents.reference`, built
  and cached at its first episode on a map).

:func:`scripted_driver` is the one factory of the three scripted drivers by name (``demo-rl demos generate``'s
``--driver``), with a driver config and optional quantisation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from demo_rl.agents.base import Agent
from demo_rl.agents.reference import ReferenceAgent
from demo_rl.drivers import (
    DRIVER_NAMES,
    CarDriverConfig,
    DroneDriverConfig,
    HumanModelConfig,
    check_driven,
    make_driver,
)
from demo_rl.drivers.quantise import QuantisedDriver
from demo_rl.errors import ConfigError

HEURISTIC_AGENTS = {"heuristic": False, "heuristic-quantised": True}
"""Agent names of the scripted drivers → whether their actions are quantised."""
REFERENCE_AGENT = "reference"
"""The agent name of the reference tracker."""
HUMAN_MODEL_AGENT = "human-model"
"""The agent name of the human model (:class:`demo_rl.drivers.human.HumanModelDriver`, default settings)."""
NAMED_AGENTS = (*HEURISTIC_AGENTS, HUMAN_MODEL_AGENT, REFERENCE_AGENT)
"""The agent specs that are names, not model files."""
SCRIPTED_DRIVERS = ("heuristic", REFERENCE_AGENT, HUMAN_MODEL_AGENT)
"""Names :func:`scripted_driver` knows: the heuristic driver, the tracker of the map's reference trajectory
(built and cached at its first episode on a map), and the human model (the quantised heuristic with a person's
reaction delay, cruise speed, key holds and late braking: :mod:`demo_rl.drivers.human`)."""


def scripted_driver(
    name: str,
    vehicle: str,
    env: gym.Env[Any, Any] | None = None,
    *,
    quantise: bool = False,
    config: CarDriverConfig | DroneDriverConfig | HumanModelConfig | None = None,
) -> Agent:
    """A scripted driver by name: one of :data:`SCRIPTED_DRIVERS`.

    Args:
        name: "heuristic", "reference" or "human-model".
        vehicle: a vehicle of :data:`demo_rl.vehicles.VEHICLES`.
        env: if given, checked to be an env of ``vehicle``.
        quantise: -1/0/+1 actions per axis (keyboard-like); the human model is always quantised and ignores it.
        config: driver settings (none for the reference tracker); see :func:`demo_rl.drivers.make_driver`.

    Raises:
        ConfigError: unknown name or vehicle, a config for another driver or vehicle, or an env of another vehicle.
    """
    if name != REFERENCE_AGENT:
        if name not in DRIVER_NAMES:
            raise ConfigError(f"unknown driver {name!r} (known: {', '.join(SCRIPTED_DRIVERS)})")
        return make_driver(name, vehicle, env, quantise=quantise, config=config)
    check_driven(vehicle, env)
    if config is not None:
        raise ConfigError("the reference tracker takes no driver config")
    driver = ReferenceAgent(vehicle)
    return QuantisedDriver(driver, vehicle) if quantise else driver


def named_agent(spec: str, vehicle: str, env: gym.Env[Any, Any]) -> Agent:
    """The agent of a name of :data:`NAMED_AGENTS` on ``env``.

    Raises:
        ConfigError: ``spec`` is not one of :data:`NAMED_AGENTS`, or ``env`` is of another vehicle.
    """
    if spec in HEURISTIC_AGENTS:
        return make_driver("heuristic", vehicle, env, quantise=HEURISTIC_AGENTS[spec])
    if spec == HUMAN_MODEL_AGENT:
        return make_driver(HUMAN_MODEL_AGENT, vehicle, env)
    if spec == REFERENCE_AGENT:
        return ReferenceAgent(vehicle)
    raise ConfigError(f"unknown agent {spec!r}: not one of {', '.join(NAMED_AGENTS)}")


__all__ = [
    "HEURISTIC_AGENTS",
    "HUMAN_MODEL_AGENT",
    "NAMED_AGENTS",
    "REFERENCE_AGENT",
    "SCRIPTED_DRIVERS",
    "named_agent",
    "scripted_driver",
]
