import math

import numpy as np
import pytest

from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.maps.model import MazeMap, Pose
from demo_rl.planning.lower_bound import lower_bound_s, straight_line_time
from demo_rl.vehicles import CAR, DRONE


def test_drone_closed_form() -> None:
    k, v = DRONE.drag, DRONE.top_speed
    t = 5.0
    d = v * (t - (1 - math.exp(-k * t)) / k)
    assert straight_line_time(d, DRONE) == pytest.approx(t, abs=1e-9)


def test_car_time_is_between_top_speed_and_constant_acceleration_bounds() -> None:
    d = 200.0
    t = straight_line_time(d, CAR)
    assert d / CAR.top_speed < t
    a0 = CAR.engine_force / CAR.mass
    assert t > math.sqrt(2 * d / a0)


@pytest.mark.parametrize("env_cls, vehicle", [(CarMazeEnv, "car"), (DroneMazeEnv, "drone")])
def test_full_throttle_on_an_open_map_is_just_above_the_bound(env_cls: type, vehicle: str) -> None:
    m = MazeMap("open", (120.0, 20.0), Pose(5.0, 10.0, 0.0), (115.0, 10.0), ())
    lb = lower_bound_s(m, vehicle)
    env = env_cls(map=m)
    env.reset(seed=0)
    while True:
        _, _, te, tr, info = env.step(np.array([1.0, 0.0]))
        if te or tr:
            break
    assert info["success"]
    # The env counts whole 50 ms steps and starts its sub-step integration from rest: within a step of the bound.
    assert lb <= info["time_s"] <= lb + 0.1
