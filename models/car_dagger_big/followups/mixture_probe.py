"""Where a mixture-head car clone stops on a built-in map: its mixture there, and the nearest labelled states.

    python mixture_probe.py POLICY.zip DAGGER_DATA.npz MAP STEPS

Drives the clone deterministically for STEPS steps on MAP (episode seed 0), then prints the observation, the
mixture's weights and component means, and the throttle labels of the run's nearest labelled states (Euclidean
distance in observation space).
"""

import sys

import numpy as np
import torch as th
from stable_baselines3 import PPO

from demo_rl.finetune.vec import env_class
from demo_rl.mixture import component_weights


def fmt(x: np.ndarray, digits: int = 2) -> str:
    return np.array2string(np.asarray(x), precision=digits, suppress_small=True, max_line_width=200)


def main(policy: str, data: str, map_name: str, steps: int) -> None:
    model = PPO.load(policy)
    arrays = np.load(data)
    obs, acts = arrays["obs"], arrays["acts"]
    env = env_class("car")(map=map_name)
    o, _ = env.reset(seed=0)
    for _ in range(steps):
        a, _ = model.predict(o, deterministic=True)
        o, *_ = env.step(a)
    state = env.vehicle_state()
    print(f"after {steps} steps: x {state['x']:.1f} y {state['y']:.1f} forward speed {state['v_forward']:.2f}")
    print("observation", fmt(o))
    print("mixture weights", fmt(component_weights(model.policy, o[None])[0], 3))
    dist = model.policy.get_distribution(th.as_tensor(o[None], dtype=th.float32))
    print("component means (throttle, steer)", fmt(dist.component_means()[0].detach().numpy()))
    dist_to = np.linalg.norm(obs - o, axis=1)
    order = np.argsort(dist_to)
    ranks = dist_to[order[[0, 9, 49, 199]]]
    print(f"nearest labelled states: distances {fmt(ranks, 3)} (1st, 10th, 50th, 200th)")
    for k in (10, 50, 200):
        near = acts[order[:k]]
        print(f"  {k} nearest: throttle label > 0 in {np.mean(near[:, 0] > 0):.0%}, mean label {fmt(near.mean(0))}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
