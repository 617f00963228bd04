"""The vehicles' sub-steps through Chipmunk's C functions equal the same sub-steps through pymunk's properties."""

import math
from collections.abc import Sequence

import numpy as np
import pytest

from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.envs.kernels import car_velocity_update
from demo_rl.envs.physics import CarDynamics, DroneDynamics


def car_apply_through_properties(self: CarDynamics, action: Sequence[float], dt: float) -> None:
    """The car's sub-step as it was written against pymunk's Body properties."""
    body = self.body
    px, py = body.position
    vx, vy = body.velocity
    throttle, steer = float(action[0]), float(action[1])
    nvx, nvy, nw = car_velocity_update(
        px, py, body.angle, vx, vy, body.angular_velocity, throttle, steer, dt, self.spec.mass, body.moment,
        self._params,
    )  # fmt: skip
    body.velocity = (nvx, nvy)
    body.angular_velocity = nw
    self.throttle, self.steer = throttle, steer


def drone_apply_through_properties(self: DroneDynamics, action: Sequence[float], dt: float) -> None:
    """The drone's sub-step as it was written against pymunk's Body properties."""
    ax, ay = float(action[0]), float(action[1])
    norm = math.hypot(ax, ay)
    if norm > 1.0:
        ax, ay = ax / norm, ay / norm
    body = self.body
    vx, vy = body.velocity
    k, a = self.spec.drag, self.max_accel
    body.velocity = (vx + (a * ax - k * vx) * dt, vy + (a * ay - k * vy) * dt)
    self.accel = (ax, ay)


def _trajectory(cls: type, steps: int) -> list[tuple]:
    env = cls(map=None, difficulty=0.6, stall_timeout_s=3.0)
    obs, _ = env.reset(seed=11)
    rng = np.random.default_rng(4)
    out = [(obs.copy(),)]
    resets = 0
    for k in range(steps):
        if k % 25 == 0:  # hold each random action for 25 steps: the vehicle gets up to speed and meets walls
            action = rng.uniform(-1, 1, size=2)
        obs, r, te, tr, info = env.step(action)
        body = env.world_body
        out.append((obs.copy(), r, te, tr, info["collisions"], tuple(body.position), tuple(body.velocity)))
        if te or tr:
            obs, _ = env.reset()
            resets += 1
            out.append((obs.copy(),))
    assert resets >= 3
    return out


@pytest.mark.parametrize(
    ("cls", "dyn", "old"),
    [
        (CarMazeEnv, CarDynamics, car_apply_through_properties),
        (DroneMazeEnv, DroneDynamics, drone_apply_through_properties),
    ],
)
def test_direct_sub_steps_equal_the_pymunk_property_path(
    cls: type, dyn: type, old: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Observations, rewards, ends, crashes and positions bit for bit over 1,500 steps with resets and crashes."""
    fast = _trajectory(cls, 1500)
    monkeypatch.setattr(dyn, "apply", old)
    slow = _trajectory(cls, 1500)
    assert len(fast) == len(slow)
    for a, b in zip(fast, slow, strict=True):
        assert len(a) == len(b)
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
    assert any(len(x) > 1 and x[4] > 0 for x in fast)  # the vehicle hit walls along the way
