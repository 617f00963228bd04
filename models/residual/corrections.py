"""The corrections a residual checkpoint makes on A–E (deterministic, before scaling) and its action std: what
amendment 2 of ``rule.md`` looked at.

    python models/residual/corrections.py VEHICLE CHECKPOINT.zip
"""

import sys

import numpy as np
from stable_baselines3 import PPO

from demo_rl.finetune.vec import env_class
from demo_rl.residual import ResidualWrapper, residual_of

vehicle, path = sys.argv[1], sys.argv[2]
model = PPO.load(path, device="cpu")
cfg = residual_of(model)
assert cfg is not None, f"{path} is not a residual model"
print(f"{path}: action std {np.exp(model.policy.log_std.detach().numpy()).round(3)}")
print("map | finished | time (s) | crashes | mean correction | mean |correction| | mean base action")
for name in "ABCDE":
    env = ResidualWrapper(env_class(vehicle)(map=name), cfg)
    obs, _ = env.reset(seed=0)
    done, corrections, bases, info = False, [], [], {}
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        corrections.append(np.clip(action, -1, 1))
        bases.append(obs[-2:])
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    c, b = np.array(corrections), np.array(bases)
    print(
        f"{name} | {info['success']} | {info['time_s']:.2f} | {info['collisions']} | {c.mean(0).round(3)} | "
        f"{np.abs(c).mean(0).round(3)} | {b.mean(0).round(2)}"
    )
