"""The heuristic drivers finish small maps without crashing, continuous and keyboard-quantised."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from demo_rl.drivers import CarDriverConfig, HeuristicCarDriver, make_driver
from demo_rl.envs.registration import ENV_IDS
from demo_rl.errors import ConfigError
from demo_rl.maps.model import MazeMap


def drive(vehicle: str, m: MazeMap, quantise: bool = False, **env_kw: Any) -> tuple[dict[str, Any], list[np.ndarray]]:
    env = gym.make(ENV_IDS[vehicle], map=m, **env_kw)
    driver = make_driver("heuristic", vehicle, env, quantise=quantise)
    obs, info = env.reset(seed=3)
    driver.reset(env)
    actions = []
    done = False
    while not done:
        a = driver.act(obs, env)
        actions.append(a)
        obs, _, terminated, truncated, info = env.step(a)
        done = terminated or truncated
    return info, actions


@pytest.mark.parametrize("vehicle", ["car", "drone"])
@pytest.mark.parametrize("quantise", [False, True])
def test_finishes_the_wall_map_without_crashing(vehicle: str, quantise: bool, wall_map: MazeMap) -> None:
    info, actions = drive(vehicle, wall_map, quantise)
    assert info["success"] and info["collisions"] == 0
    assert info["time_s"] < 6.0  # the lower bound is about 3.2 s
    assert all(a.dtype == np.float32 and a.shape == (2,) for a in actions)
    if quantise:
        assert set(np.unique(np.concatenate(actions)).tolist()) <= {-1.0, 0.0, 1.0}


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_turns_around_when_starting_backwards(vehicle: str, backwards_map: MazeMap) -> None:
    info, _ = drive(vehicle, backwards_map)
    assert info["success"] and info["collisions"] == 0


def test_car_manoeuvres_out_of_a_dead_end_start(backwards_map: MazeMap) -> None:
    # Facing the left wall 6 m away: the forward turn does not fit, so it must back up first.
    env = gym.make(ENV_IDS["car"], map=backwards_map)
    driver = HeuristicCarDriver()
    obs, _ = env.reset(seed=0)
    driver.reset(env)
    done, throttles = False, []
    while not done:
        a = driver.act(obs, env)
        throttles.append(a[0])
        obs, _, terminated, truncated, info = env.step(a)
        done = terminated or truncated
    assert info["success"] and info["collisions"] == 0
    assert driver.manoeuvres >= 1 and min(throttles) < 0


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_avoids_unexpected_obstacles(vehicle: str, wall_map: MazeMap) -> None:
    info, _ = drive(vehicle, wall_map, unexpected_obstacles=2)
    assert info["success"]


def test_deterministic(wall_map: MazeMap) -> None:
    a1 = drive("car", wall_map)[1]
    a2 = drive("car", wall_map)[1]
    assert len(a1) == len(a2) and all(np.array_equal(x, y) for x, y in zip(a1, a2, strict=True))


def test_make_driver_rejects_bad_input(wall_map: MazeMap) -> None:
    car_env = gym.make(ENV_IDS["car"], map=wall_map)
    with pytest.raises(ConfigError, match="unknown driver"):
        make_driver("pid", "car")
    with pytest.raises(ConfigError, match="unknown vehicle"):
        make_driver("heuristic", "boat")
    with pytest.raises(ConfigError, match="cannot drive"):
        make_driver("heuristic", "drone", car_env)
    with pytest.raises(ConfigError, match="DroneDriverConfig"):
        make_driver("heuristic", "drone", config=CarDriverConfig())
    drone_driver = make_driver("heuristic", "drone")
    car_env.reset(seed=0)
    with pytest.raises(ConfigError, match="cannot drive"):
        drone_driver.reset(car_env)


def test_car_expert_decides_afresh_when_pushed_off_its_manoeuvre() -> None:
    from demo_rl.drivers import CarDriverConfig, make_driver
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.maps.generator import generate_map

    env = CarMazeEnv(map=None)
    outcome = {}
    for research in (True, False):
        obs, _ = env.reset(seed=0, options={"map": generate_map(0, 1.0, "car")})
        driver = make_driver("heuristic", "car", env, config=CarDriverConfig(research_manoeuvres=research))
        driver.reset(env)
        driver.act(obs, env)
        assert driver.mode == "manoeuvre"  # this start faces away from the route
        # Someone else drives: full throttle, steering against the manoeuvre's first arc.
        push = np.array([1.0, -np.sign(driver._man.steer[0] or 1.0)], dtype=np.float32)
        for _ in range(30):
            obs, *_ = env.step(push)
            driver.act(obs, env)
        outcome[research] = driver.manoeuvres
    # The default re-searches the same manoeuvre in place; DAgger's setting leaves it and decides again.
    assert outcome[True] == 1 and outcome[False] > 1


@pytest.mark.parametrize("driver", ["heuristic", "human-model"])
def test_the_drone_drivers_ignore_the_standstill_clock(driver: str) -> None:
    """The drone drivers read the maximum acceleration from its own observation slot: with the standstill clock
    after it (what pretraining and fine-tuning observe) they fly the same episode."""
    from demo_rl.agents.evaluator import run_episode
    from demo_rl.drivers import make_driver
    from demo_rl.envs.config import TRAINING_OBSERVATION
    from demo_rl.envs.drone import DroneMazeEnv

    runs = []
    for observation in (None, TRAINING_OBSERVATION):
        env = DroneMazeEnv(map="C", **({} if observation is None else {"observation": observation}))
        runs.append(run_episode(make_driver(driver, "drone", env), env, 0))
    assert runs[0].info["success"] and runs[0].info["collisions"] >= 0
    assert runs[0].steps == runs[1].steps and np.array_equal(runs[0].positions, runs[1].positions)
