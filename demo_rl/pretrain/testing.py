"""Small real demo files for tests of pretraining and fine-tuning (shipped like ``imitation.testing``).

The demonstrator is a deterministic function of the observation (steer toward the first observed checkpoint,
throttle from its distance), so behaviour cloning can match it exactly and tests can measure how well it did.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np

from demo_rl.envs.registration import ENV_IDS
from demo_rl.vehicles import DEFAULT_VEHICLE, vehicle_info


def scripted_action(obs: np.ndarray, vehicle: str) -> np.ndarray:
    """The demonstrator's action for ``obs``."""
    x, y = float(obs[0]), float(obs[1])
    if vehicle_info(vehicle).steered:
        angle = math.atan2(y, x)
        steer = float(np.clip(-2.0 * angle, -1, 1))
        throttle = float(np.clip(0.9 - abs(angle), -0.5, 1.0))
        return np.array([throttle, steer], dtype=np.float32)
    n = math.hypot(x, y) + 1e-6
    return np.array([x / n, y / n], dtype=np.float32)


def write_scripted_demos(
    path: str | Path,
    vehicle: str = DEFAULT_VEHICLE,
    episodes: int = 4,
    map_name: str = "C",
    seed: int = 0,
    max_steps: int = 400,
) -> Path:
    """Record ``episodes`` scripted episodes on ``map_name`` into ``path``; returns the path."""
    from demo_rl.data import DemoMetadata, DemoWriter

    env = gym.make(ENV_IDS[vehicle], map=map_name)
    meta = DemoMetadata.for_env(env, description=f"scripted test demos ({vehicle}, map {map_name})")
    with DemoWriter(path, meta) as w:
        for ep in range(episodes):
            obs, _ = env.reset(seed=seed + ep)
            w.begin_episode(obs, map_spec=map_name, seed=seed + ep, participant="test", driver="scripted")
            for _ in range(max_steps):
                a = scripted_action(obs, vehicle)
                obs, r, te, tr, info = env.step(a)
                tr = tr or _ == max_steps - 1
                w.add_step(a, obs, r, te, tr)
                if te or tr:
                    break
            w.end_episode(success=bool(info["success"]), time_s=float(info["time_s"]))
    env.close()
    return Path(path)
