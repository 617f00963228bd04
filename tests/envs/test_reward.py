"""The reward options (``MazeEnvConfig.reward``): the terms sum to the reward, the discounted geodesic shaping
telescopes, a faster crash costs more, the same seed gives the same rewards, and bad settings are refused."""

import math
from typing import Any

import numpy as np
import pytest

from demo_rl.drivers import make_driver
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.envs.reward import RewardConfig
from demo_rl.errors import ConfigError
from demo_rl.maps.model import MazeMap, Pose
from demo_rl.planning.geodesic import GeodesicField

GAMMA = 0.997
K = 0.3
OPTIONS = {
    "progress_potential": "geodesic",
    "progress_discount": GAMMA,
    "crash_penalty_mode": "flat+speed",
    "crash_speed_penalty": 0.2,
}


def _scripted(env: CarMazeEnv | DroneMazeEnv, seed: int) -> list[tuple[float, dict, tuple[float, float], list, Any]]:
    """An episode on a real map: the heuristic driver, with a stretch of full throttle and full steering (into a
    wall) after 3 s; per step the reward, info, position, the impact speeds of the step's crashes and the env's
    reward terms."""
    obs, _ = env.reset(seed=seed)
    driver = make_driver("heuristic", env.vehicle, env)
    driver.reset(env)
    out = []
    for t in range(3000):
        if 60 <= t < 110:
            action = np.array([1.0, 1.0]) if env.vehicle == "car" else np.array([0.0, 1.0])
        else:
            action = driver.act(obs, env)
        seen = len(env.world.contacts.impact_speeds)
        obs, r, te, tr, info = env.step(action)
        st = env.vehicle_state()
        out.append((r, info, (st["x"], st["y"]), env.world.contacts.impact_speeds[seen:], env.reward_terms))
        if t == 110:
            driver.reset(env)  # the driver takes over again from where the stretch left the vehicle
        if te or tr:
            break
    return out


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_the_terms_sum_to_the_reward_and_the_discounted_shaping_telescopes(cls: type) -> None:
    env = cls(map="C", progress_reward=K, reward=OPTIONS)
    steps = _scripted(env, 0)
    info_end = steps[-1][1]
    assert info_end["success"] and info_end["collisions"] >= 1
    field = GeodesicField.for_map(env.maze_map, env.vehicle_spec.planning_clearance)  # built independently
    d_prev = field.distance(*env.maze_map.start_xy)
    discounted, passed, crashes = 0.0, 0, 0
    flat = {"car": 3.0, "drone": 0.1}[cls.vehicle]
    for t, (r, info, pos, speeds, terms) in enumerate(steps):
        done = t == len(steps) - 1
        d = 0.0 if done else field.distance(*pos)
        time_cost = -0.1 * 0.05
        shaping = K * (d_prev - GAMMA * d)
        new = info["collisions"] - crashes
        assert len(speeds) == new and all(v >= 0 for v in speeds)
        crash = -(flat * new + 0.2 * sum(speeds))
        gained = info["checkpoints_passed"] - passed
        assert r == pytest.approx(time_cost + shaping + crash + gained, abs=1e-9), t
        assert (terms.time, terms.crash, terms.checkpoints, terms.stall) == pytest.approx((time_cost, crash, gained, 0))
        assert terms.shaping == pytest.approx(shaping, abs=1e-12) and terms.total == pytest.approx(r, abs=1e-12)
        discounted += GAMMA**t * shaping
        d_prev, passed, crashes = d, info["checkpoints_passed"], info["collisions"]
    # Σ γᵗ (d_t − γ d_{t+1}) = d_0 − γᵀ d_T, and d_T = 0 at the goal: the shaping pays k × the start's distance.
    assert discounted == pytest.approx(K * field.distance(*env.maze_map.start_xy), rel=1e-9)
    assert sum(sum(x[3]) for x in steps) > 1.0  # the crashes had a speed


def _wall_crash(vehicle: str, start_x: float, **reward: object) -> tuple[float, float, float]:
    """Full throttle at the left wall from ``start_x``: (crash reward, impact speed, speed in the step before)."""
    m = MazeMap("wall", (60.0, 20.0), Pose(start_x, 10.0, math.pi), (55.0, 10.0), ())
    env = (CarMazeEnv if vehicle == "car" else DroneMazeEnv)(map=m, reward=reward)
    env.reset(seed=0)
    action = np.array([1.0, 0.0]) if vehicle == "car" else np.array([-1.0, 0.0])
    for _ in range(200):
        before = env.vehicle_state()["speed"]
        _, r, _, _, info = env.step(action)
        if info["collisions"]:
            return r, env.world.contacts.impact_speeds[0], before
    raise AssertionError("no crash")


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_a_faster_crash_costs_more_with_the_speed_penalty(vehicle: str) -> None:
    speed = {"crash_penalty_mode": "speed", "crash_speed_penalty": 0.3}
    r_slow, v_slow, before_slow = _wall_crash(vehicle, 8.0, **speed)
    r_fast, v_fast, before_fast = _wall_crash(vehicle, 30.0, **speed)
    assert 3.0 < v_slow < v_fast  # m/s, head-on: the speed the vehicle had
    assert v_slow == pytest.approx(before_slow, rel=0.1) and v_fast == pytest.approx(before_fast, rel=0.1)
    assert r_slow == pytest.approx(-0.005 - 0.3 * v_slow) and r_fast == pytest.approx(-0.005 - 0.3 * v_fast)
    assert r_fast < r_slow
    flat = {"car": 3.0, "drone": 0.1}[vehicle]
    both, _, _ = _wall_crash(vehicle, 30.0, crash_penalty_mode="flat+speed", crash_speed_penalty=0.3)
    assert both == pytest.approx(-0.005 - flat - 0.3 * v_fast)
    paper, v, _ = _wall_crash(vehicle, 30.0)
    assert paper == pytest.approx(-0.005 - flat) and v == v_fast  # the flat default; the speed is recorded anyway


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_the_same_seed_gives_the_same_rewards(cls: type) -> None:
    def rewards(seed: int) -> list[float]:
        env = cls(map=None, difficulty=1.0, progress_reward=K, reward=OPTIONS)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = []
        for _ in range(300):
            _, r, te, tr, _ = env.step(env.action_space.sample())
            out.append(r)
            if te or tr:
                env.reset()
        return out

    a, b, c = rewards(5), rewards(5), rewards(6)
    assert a == b and a != c


def test_the_default_reward_is_unchanged_and_bad_settings_are_refused() -> None:
    plain = CarMazeEnv(map="C", progress_reward=K)
    path = CarMazeEnv(map="C", progress_reward=K, reward={"progress_potential": "path", "crash_penalty_mode": "flat"})
    plain.reset(seed=1)
    path.reset(seed=1)
    for t in range(100):
        a = np.array([1.0, math.sin(t / 7)])
        assert plain.step(a)[1] == path.step(a)[1]
    for bad, message in (
        ({"progress_discount": 1.5}, "progress_discount must be in"),
        ({"progress_discount": 0.0}, "progress_discount must be in"),
        ({"crash_speed_penalty": 0.3}, "needs crash_penalty_mode"),
        ({"crash_penalty_mode": "speed"}, "needs crash_speed_penalty > 0"),
        ({"crash_penalty_mode": "speed", "crash_speed_penalty": -1.0}, "must be a number ≥ 0"),
        ({"progress_potential": "euclid"}, "is not one of"),
    ):
        with pytest.raises(ConfigError, match=message):
            CarMazeEnv(map="C", progress_reward=K, reward=bad)
    with pytest.raises(ConfigError, match="shape progress_reward"):
        CarMazeEnv(map="C", reward={"progress_potential": "geodesic"})
    assert RewardConfig().crash_cost(3.0, 2, [5.0, 1.0]) == 6.0
