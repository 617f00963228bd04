"""How hard the drone clone accelerates, beside its expert's label, along the clone's own path.

    python action_norm.py POLICY.zip [POLICY.zip ...]

For each policy and each of the validation maps A-C and test map D (deterministic actions, reset seed 0), prints
the episode's time and crashes, the mean length of the clone's action and of the expert's label at the same
states (both capped at 1, as the env caps them), how often each is above 0.9, and the mean cosine between them.
The expert is drone_kl's DAgger expert: the heuristic driver with expert_margin 0.4.
"""

import sys

import numpy as np
from stable_baselines3 import PPO

from demo_rl.drivers import make_driver
from demo_rl.finetune.vec import env_class
from demo_rl.pretrain.dagger import expert_config


def main(paths: list[str]) -> None:
    for path in paths:
        model = PPO.load(path, device="cpu")
        for name in "ABCD":
            env = env_class("drone")(map=name)
            obs, _ = env.reset(seed=0)
            expert = make_driver("heuristic", "drone", env, config=expert_config("drone", 0.4, False, {}))
            expert.reset(env)
            own, label, cosine = [], [], []
            while True:
                action, _ = model.predict(obs, deterministic=True)
                a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
                e = np.asarray(expert.act(obs, env), dtype=np.float64)
                own.append(min(1.0, float(np.linalg.norm(a))))
                label.append(min(1.0, float(np.linalg.norm(e))))
                cosine.append(float(a @ e / (np.linalg.norm(a) * np.linalg.norm(e) + 1e-9)))
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            o, lab = np.array(own), np.array(label)
            print(
                f"{path} {name}: {info['time_s']:.2f} s, {info['collisions']} crashes | |action| {o.mean():.3f}, "
                f"|label| {lab.mean():.3f} | > 0.9: action {np.mean(o > 0.9):.2f}, label {np.mean(lab > 0.9):.2f} "
                f"| cosine {np.mean(cosine):.3f}"
            )


if __name__ == "__main__":
    main(sys.argv[1:])
