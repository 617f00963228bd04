"""A car policy with sampled (not mean) actions on the first N validation maps (seeds 20,000,000 + i).

    python stochastic_actions.py POLICY.zip N stoch|det

Prints per map: index, success, time (s), crashes, checkpoints passed; then the success rate and mean time
(150 s for a map not finished). torch is seeded, so a rerun samples the same actions.
"""

import sys
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO

from demo_rl.envs.rollout import run_episode
from demo_rl.finetune.vec import env_class
from demo_rl.maps.generator import generate_map


class SampledAgent:
    """The model's action, sampled from its Gaussian (or its mean with ``deterministic``)."""

    def __init__(self, model: Any, deterministic: bool) -> None:
        self.model = model
        self.deterministic = deterministic

    def reset(self, env: Any) -> None:
        pass

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32)


def main(policy: str, n: int, deterministic: bool) -> None:
    torch.manual_seed(0)
    agent = SampledAgent(PPO.load(policy), deterministic)
    finished, times = 0, []
    for i in range(n):
        seed = 20_000_000 + i
        info = run_episode(agent, env_class("car")(map=generate_map(seed, 1.0, "car", None)), seed).info
        finished += bool(info["success"])
        times.append(info["time_s"] if info["success"] else 150.0)
        print(i, info["success"], round(info["time_s"], 2), info["collisions"], info["checkpoints_passed"], flush=True)
    print("success", finished / n, "mean", np.mean(times))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3] == "det")
