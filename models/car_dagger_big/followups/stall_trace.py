"""Trace a car policy beside the heuristic expert's label, every EVERY steps of one episode.

    python stall_trace.py POLICY.zip SEED STEPS EVERY [MAP]

MAP is a built-in map name; without it, the random map of difficulty 1.0 with seed SEED (as ``demo-rl evaluate
--random`` builds them). Prints position, heading, forward speed, the policy's action, the expert's label, the
first checkpoint (relative) and the front and back lidar rays.
"""

import math
import sys

import numpy as np
from stable_baselines3 import PPO

from demo_rl.drivers import HeuristicCarDriver
from demo_rl.finetune.vec import env_class
from demo_rl.maps.generator import generate_map
from demo_rl.pretrain.dagger import expert_config


def main(policy: str, seed: int, steps: int, every: int, map_name: str | None) -> None:
    model = PPO.load(policy)
    maze = map_name if map_name else generate_map(seed, 1.0, "car", None)
    env = env_class("car")(map=maze)
    slots = {f.name: slice(f.start, f.stop) for f in env.observation_layout}
    first_checkpoint = slice(slots["checkpoints"].start, slots["checkpoints"].start + 2)
    lidar = slots["lidar"]
    front, back = slice(lidar.start, lidar.start + 9), slice(lidar.start + 9, lidar.stop)  # 9 front, 3 back rays
    obs, _ = env.reset(seed=seed)
    expert = HeuristicCarDriver(expert_config("car"))
    expert.reset(env)
    for t in range(steps):
        action, _ = model.predict(obs, deterministic=True)
        label = expert.act(obs, env)
        st = env.vehicle_state()
        if t % every == 0:
            print(
                t,
                f"x {st['x']:.1f} y {st['y']:.1f} h {math.degrees(st['heading']):.0f} vf {st['v_forward']:.2f}",
                f"a {np.round(action, 2)} exp {np.round(label, 2)} cp0 {obs[first_checkpoint].round(2)}",
                f"lf {obs[front].round(1)} b {obs[back].round(1)}",
            )
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            print("end", t, info["success"])
            break


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5] if len(sys.argv) > 5 else None)
