"""Sampled vs deterministic success of a car clone in the fine-tuning env, with and without the stall limit.

    python diag.py MODEL N DIFFICULTY [STD [SETTINGS]]

e.g. ``python diag.py models/car_hold3_seed0.zip 40 0.85 0.05 "[(False, 30.0)]"``. SETTINGS is a Python list of
``(deterministic, stall_timeout_s)`` pairs (default: the five of ``rule.md``); STD overrides the zip's action std.
The env is the fine-tuning one of ``car_hold3``'s clock (hold 0.5 s, scale 8 s), on training maps 1000 + i.
"""

import ast
import sys

import numpy as np
import torch as th

from demo_rl.envs.maze_env import CarMazeEnv
from demo_rl.policy import load_ppo, set_action_std

DEFAULT = [(True, 0.0), (True, 8.0), (False, 8.0), (False, 30.0), (False, 0.0)]

model = load_ppo(sys.argv[1], sys.argv[1])
if len(sys.argv) > 4:
    set_action_std(model.policy, float(sys.argv[4]))
print("std", th.exp(model.policy.log_std).flatten().tolist()[:4], flush=True)
n, difficulty = int(sys.argv[2]), float(sys.argv[3])
for deterministic, stall in ast.literal_eval(sys.argv[5]) if len(sys.argv) > 5 else DEFAULT:
    env = CarMazeEnv(
        map=None,
        standstill_time=True,
        standstill_hold=0.5,
        standstill_scale=8.0,
        stall_timeout_s=stall,
        stall_penalty=5.0,
        progress_reward=0.3,
    )
    wins = stalls = crashes = 0
    times = []
    for i in range(n):
        obs, info = env.reset(seed=1000 + i, options={"difficulty": difficulty})
        model.set_random_seed(i)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=deterministic)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        wins += info["success"]
        stalls += info["stalled"]
        crashes += info["collisions"]
        if info["success"]:
            times.append(info["time_s"])
    mean = np.mean(times) if times else float("nan")
    print(
        f"det={deterministic} stall={stall}: success {wins}/{n}, stalled {stalls}, crashes {crashes}, "
        f"mean time {mean:.2f}",
        flush=True,
    )
