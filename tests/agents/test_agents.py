"""The agents layer: every adapter from demo_rl.agents, on real envs (map C) and real model zips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from demo_rl.agents import (
    NAMED_AGENTS,
    SCRIPTED_DRIVERS,
    ModelAgent,
    ReferenceAgent,
    ResidualAgent,
    agent_label,
    load_agent,
    scripted_driver,
)
from demo_rl.drivers import DRIVER_NAMES, HumanModelConfig, QuantisedDriver, make_driver
from demo_rl.envs.registration import env_class
from demo_rl.envs.rollout import run_episode
from demo_rl.errors import ConfigError, ModelError
from demo_rl.policies.residual import ResidualConfig
from demo_rl.policies.testing import tiny_model
from demo_rl.vehicles import VEHICLES


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_the_heuristic_by_name_finishes_map_c(vehicle: str) -> None:
    env = env_class(vehicle)(map="C")
    roll = run_episode(load_agent("heuristic", vehicle, env), env, seed=0)
    assert roll.info["success"] and roll.steps > 10


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_quantised_and_human_model_press_keys(vehicle: str) -> None:
    env = env_class(vehicle)(map="C")
    for spec in ("heuristic-quantised", "human-model"):
        agent = load_agent(spec, vehicle, env)
        obs, _ = env.reset(seed=0)
        agent.reset(env)
        for _ in range(30):
            action = agent.act(obs, env)
            assert set(np.unique(action)) <= {-1.0, 0.0, 1.0}
            obs, *_ = env.step(action)


def test_the_reference_is_an_agent_of_the_agents_layer_not_a_driver() -> None:
    env = env_class(VEHICLES[0])(map="C")
    assert isinstance(load_agent("reference", VEHICLES[0], env), ReferenceAgent)
    quantised = scripted_driver("reference", VEHICLES[0], env, quantise=True)
    assert isinstance(quantised, QuantisedDriver) and isinstance(quantised.inner, ReferenceAgent)
    assert "reference" in SCRIPTED_DRIVERS and "reference" not in DRIVER_NAMES
    with pytest.raises(ConfigError, match="unknown driver"):
        make_driver("reference", VEHICLES[0])


def test_scripted_driver_checks_its_arguments() -> None:
    car, drone = VEHICLES
    with pytest.raises(ConfigError, match="unknown driver 'pid'"):
        scripted_driver("pid", car)
    with pytest.raises(ConfigError, match="takes no driver config"):
        scripted_driver("reference", car, config=HumanModelConfig())
    with pytest.raises(ConfigError, match="cannot drive"):
        scripted_driver("reference", drone, env_class(car)(map="C"))
    with pytest.raises(ConfigError, match="unknown vehicle"):
        scripted_driver("reference", "boat")


def test_labels_and_unknown_specs(tmp_path: Path) -> None:
    assert [agent_label(n) for n in NAMED_AGENTS] == list(NAMED_AGENTS)
    assert agent_label("models/car.zip") == "car" and agent_label("runs/bc") == "bc"
    env = env_class(VEHICLES[0])(map="C")
    with pytest.raises(ConfigError, match="unknown agent 'nobody'"):
        load_agent("nobody", VEHICLES[0], env)
    with pytest.raises(ModelError):
        load_agent(str(tmp_path / "missing.zip"), VEHICLES[0], env)


def test_a_model_zip_drives_through_its_card(tmp_path: Path) -> None:
    car, drone = VEHICLES
    plain = tiny_model(tmp_path / "plain.zip", car)
    residual = tiny_model(tmp_path / "residual.zip", car, residual=ResidualConfig(base="heuristic"))
    env = env_class(car)(map="C")
    model_agent = load_agent(str(plain), car, env)
    residual_agent = load_agent(str(residual), car, env)
    assert isinstance(model_agent, ModelAgent) and isinstance(residual_agent, ResidualAgent)
    for agent in (model_agent, residual_agent):
        obs, _ = env.reset(seed=0)
        agent.reset(env)
        assert agent.act(obs, env).shape == (2,)
    with pytest.raises(ModelError):
        load_agent(str(plain), drone, env_class(drone)(map="C"))
