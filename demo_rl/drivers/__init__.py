"""Heuristic drivers: scripted controllers used as the paper's "heuristic methods" baseline and as demonstrators.

``make_driver("heuristic", vehicle, env)`` returns a driver with ``reset(env)`` (after every ``env.reset``) and
``act(obs, env) -> np.float32 (2,)`` (an :class:`~demo_rl.agents.base.Agent`); ``quantise=True`` wraps it so that
every action component is -1, 0 or +1, like a keyboard (:mod:`demo_rl.drivers.quantise`);
``make_driver("human-model", vehicle, env)`` is the quantised heuristic with a person's imperfections
(:mod:`demo_rl.drivers.human`). See :mod:`demo_rl.drivers.car` and :mod:`demo_rl.drivers.drone` for how they drive
and :mod:`demo_rl.drivers.base` for what they read from the env. The reference tracker, built on these drivers,
is :mod:`demo_rl.reference`'s; all of them by name: :func:`demo_rl.agents.scripted_driver`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym

from demo_rl.drivers.car import CarDriverConfig, HeuristicCarDriver
from demo_rl.drivers.drone import DroneDriverConfig, HeuristicDroneDriver
from demo_rl.drivers.human import HumanModelConfig, HumanModelDriver
from demo_rl.drivers.quantise import QuantisedDriver
from demo_rl.errors import ConfigError
from demo_rl.vehicles import check_vehicle, load_entry, vehicle_info

if TYPE_CHECKING:  # the protocol of the agents layer, for annotations only
    from demo_rl.agents.base import Agent as Driver

DRIVER_NAMES = ("heuristic", "human-model")
"""Names :func:`make_driver` knows: the heuristic driver and the human model (the quantised heuristic with a
person's reaction delay, cruise speed, key holds and late braking: :mod:`demo_rl.drivers.human`)."""

__all__ = [
    "DRIVER_NAMES",
    "CarDriverConfig",
    "DroneDriverConfig",
    "HeuristicCarDriver",
    "HeuristicDroneDriver",
    "HumanModelConfig",
    "HumanModelDriver",
    "QuantisedDriver",
    "check_driven",
    "make_driver",
]


def check_driven(vehicle: str, env: gym.Env[Any, Any] | None) -> None:
    """Raise :class:`ConfigError` unless ``vehicle`` is known and ``env`` (if given) is an env of it."""
    check_vehicle(vehicle)
    if env is not None:
        env_vehicle = getattr(env.unwrapped, "vehicle", None)
        if env_vehicle != vehicle:
            raise ConfigError(f"a {vehicle} driver cannot drive a {env_vehicle or type(env.unwrapped).__name__} env")


def make_driver(
    name: str,
    vehicle: str,
    env: gym.Env[Any, Any] | None = None,
    *,
    quantise: bool = False,
    config: CarDriverConfig | DroneDriverConfig | HumanModelConfig | None = None,
) -> Driver:
    """A scripted driver by name.

    Args:
        name: "heuristic" or "human-model".
        vehicle: a vehicle of :data:`demo_rl.vehicles.VEHICLE_TABLE` (its driver classes come from there).
        env: if given, checked to be an env of ``vehicle`` (the driver still needs ``reset(env)`` after every
            ``env.reset``).
        quantise: return -1/0/+1 actions per axis (keyboard-like), dithered so that the average is right. The
            human model is always quantised and ignores it.
        config: driver settings (:class:`CarDriverConfig` or :class:`DroneDriverConfig`; for the human model a
            :class:`HumanModelConfig`).

    Raises:
        ConfigError: unknown name or vehicle, a config for the other vehicle or driver, or an env of another
            vehicle.
    """
    if name not in DRIVER_NAMES:
        raise ConfigError(f"unknown driver {name!r} (known: {', '.join(DRIVER_NAMES)})")
    check_driven(vehicle, env)
    driver: Driver
    if name == "human-model":
        if config is not None and not isinstance(config, HumanModelConfig):
            raise ConfigError("the human model needs a HumanModelConfig")
        return HumanModelDriver(vehicle, config)
    info = vehicle_info(vehicle)
    config_class = load_entry(info.driver_config_entry)
    if config is not None and not isinstance(config, config_class):
        raise ConfigError(f"the heuristic {vehicle} driver needs a {config_class.__name__}")
    driver = load_entry(info.driver_entry)(config)
    return QuantisedDriver(driver, vehicle) if quantise else driver
