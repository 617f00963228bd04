"""The vehicle table: one entry per vehicle, read by every layer."""

from __future__ import annotations

import gymnasium
import pytest

import demo_rl  # noqa: F401  (registers the env ids)
from demo_rl.envs.config import CRASH_PENALTY
from demo_rl.envs.registration import ENV_IDS, env_class
from demo_rl.errors import ConfigError
from demo_rl.keymap import keys_to_action
from demo_rl.vehicles import VEHICLE_TABLE, VEHICLES, check_vehicle, load_entry, spec_for, vehicle_info


def test_the_gym_ids_and_penalties_are_the_papers() -> None:
    assert ENV_IDS == {"car": "demo_rl/CarMaze-v0", "drone": "demo_rl/DroneMaze-v0"}
    assert CRASH_PENALTY == {"car": 3.0, "drone": 0.1}
    for env_id in ENV_IDS.values():
        assert env_id in gymnasium.registry


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_every_entry_names_code_that_exists(vehicle: str) -> None:
    info = vehicle_info(vehicle)
    cls = env_class(vehicle)
    assert cls is load_entry(info.env_entry) and cls.vehicle == vehicle and spec_for(vehicle) is info.spec
    assert load_entry(info.driver_entry).vehicle == vehicle
    assert isinstance(load_entry(info.driver_config_entry)(), object)
    env = cls(map="C")
    assert env.crash_penalty == info.crash_penalty
    assert env.observation_space.shape == (info.lidar_observation_size,)


def test_the_cli_choice_lists_the_table() -> None:
    from typing import get_args

    from demo_rl.cli.options import VehicleOption

    names = get_args(get_args(VehicleOption)[0])  # Annotated[Literal[names], option] -> names
    assert list(names) == list(VEHICLES) == list(VEHICLE_TABLE)


def test_the_key_map_follows_the_action_meaning() -> None:
    assert keys_to_action({"ArrowUp"}, "car").tolist() == [1.0, 0.0]  # throttle
    assert keys_to_action({"ArrowUp"}, "drone").tolist() == [0.0, 1.0]  # +y


def test_one_unknown_vehicle_error() -> None:
    for call in (lambda: vehicle_info("boat"), lambda: spec_for("boat"), lambda: env_class("boat")):
        with pytest.raises(ConfigError, match=r"unknown vehicle 'boat' \(expected one of car, drone\)"):
            call()
    with pytest.raises(ConfigError, match=r"^card: unknown vehicle"):
        check_vehicle(3, "card")
