"""How much Gaussian noise on its actions the heuristic driver tolerates: the exploration a residual policy
(``demo_rl.residual``) adds to it. Every built-in map, one episode per noise level (seed 0 for the env and the
noise), time and crashes.

Usage: ``python benchmarks/heuristic_noise.py VEHICLE [STD ...]`` (default stds 0 0.05 0.1 0.2).
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np

from demo_rl.drivers import make_driver
from demo_rl.envs.rollout import Agent, run_episode
from demo_rl.finetune.vec import env_class
from demo_rl.maps.builtin import BUILTIN_NAMES, builtin_map


class NoisyDriver:
    """The heuristic driver with N(0, std²) added to each action component, then clipped to [-1, 1]."""

    def __init__(self, driver: Agent, std: float, rng: np.random.Generator) -> None:
        self.driver, self.std, self.rng = driver, std, rng

    def reset(self, env: gym.Env[Any, Any]) -> None:
        self.driver.reset(env)

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        a = np.asarray(self.driver.act(obs, env), dtype=np.float64)
        return np.clip(a + self.rng.normal(0.0, self.std, a.shape), -1.0, 1.0).astype(np.float32)


def main(vehicle: str, stds: list[float]) -> None:
    cls = env_class(vehicle)
    print(f"{vehicle}: time (s) / crashes per noise std; 'DNF' = not finished in 150 s")
    print("map | " + " | ".join(f"std {s:g}" for s in stds))
    for name in BUILTIN_NAMES:
        cells = []
        for std in stds:
            env = cls(map=builtin_map(name), time_limit_s=150.0)
            agent = NoisyDriver(make_driver("heuristic", vehicle, env), std, np.random.default_rng(0))
            info = run_episode(agent, env, seed=0).info
            t = f"{info['time_s']:.2f}" if info["success"] else "DNF"
            cells.append(f"{t} / {info['collisions']}")
            env.close()
        print(f"{name} | " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], [float(s) for s in sys.argv[2:]] or [0.0, 0.05, 0.1, 0.2])
