"""The heuristic car on 60 random maps at difficulty 0.7 with the training envs' 8 s stall limit, without and with
noise std 0.1 on its actions: how often does it stall? (Run from the repo root.)"""

import sys

import numpy as np

from demo_rl.drivers import make_driver
from demo_rl.envs.maze_env import CarMazeEnv
from demo_rl.envs.rollout import run_episode

sys.path.insert(0, "benchmarks")
from heuristic_noise import NoisyDriver

# Output (2026-12-17): 0.0 stalled 5 success 55 of 60; 0.1 stalled 7 success 53 of 60
for std in (0.0, 0.1):
    env = CarMazeEnv(map=None, difficulty=0.7, stall_timeout_s=8.0, progress_reward=0.3)
    st = su = 0
    for i in range(60):
        env.set_task(difficulty=0.7)
        ag = NoisyDriver(make_driver("heuristic", "car", env), std, np.random.default_rng(i))
        info = run_episode(ag, env, seed=1000 + i).info
        st += bool(info["stalled"])
        su += bool(info["success"])
    print(std, "stalled", st, "success", su, "of 60")
