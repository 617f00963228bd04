"""Trace a car policy that observes its standstill time, beside the heuristic expert's label.

    python clock_trace.py POLICY.zip MAP EVERY

Runs the policy (deterministic) on the built-in MAP with ``standstill_time=True`` and prints, every EVERY
steps: position, heading, forward speed, the standstill slot, the policy's action, the expert's label and the
nine front lidar rays; then the episode's end. Also counts how often the standstill count restarted while the
car stayed within 1 m of where it stood (a bump against a wall shows as speed above 0.5 m/s for a step).
"""

import math
import sys

import numpy as np
from stable_baselines3 import PPO

from demo_rl.drivers import HeuristicCarDriver
from demo_rl.finetune.vec import env_class
from demo_rl.pretrain.dagger import expert_config


def main(policy: str, map_name: str, every: int) -> None:
    model = PPO.load(policy, device="cpu")
    env = env_class("car")(map=map_name, standstill_time=True)
    front = next(f for f in env.observation_layout if f.name == "lidar")
    obs, _ = env.reset(seed=0)
    expert = HeuristicCarDriver(expert_config("car"))
    expert.reset(env)
    restarts, anchor, last_clock = 0, None, 0.0
    for t in range(3000):
        action, _ = model.predict(obs, deterministic=True)
        label = expert.act(obs, env)
        st = env.vehicle_state()
        clock = float(obs[-1])
        if clock > 0 and anchor is None:
            anchor = (st["x"], st["y"])
        if clock == 0 and last_clock > 0 and anchor is not None:
            if math.hypot(st["x"] - anchor[0], st["y"] - anchor[1]) < 1.0:
                restarts += 1
            else:
                anchor = None
        last_clock = clock
        if t % every == 0:
            print(
                t,
                f"x {st['x']:.1f} y {st['y']:.1f} h {math.degrees(st['heading']):.0f} vf {st['v_forward']:.2f}",
                f"clock {clock:.2f} a {np.round(action, 2)} exp {np.round(label, 2)}",
                f"front {obs[front.start : front.start + 9].round(2)}",
            )
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    print("end", t, {k: info[k] for k in ("time_s", "success", "checkpoints_passed", "collisions")})
    print("standstill count restarted within 1 m of where it began:", restarts, "times")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
