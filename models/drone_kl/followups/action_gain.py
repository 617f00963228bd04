"""A diagnostic, not a driver: the drone policy with its deterministic action multiplied by each GAIN.

    python action_gain.py POLICY.zip GAIN[,GAIN...] [MAP,MAP,...]

The env caps the action's length at 1, so a gain above 1 makes the policy accelerate harder wherever its
action is shorter than 1. MAPs are built-in names (default A-E) or random-map seeds at difficulty 1.0. Prints
each map's time (nan: did not finish), then the mean over finished maps, the crashes and the DNFs.
"""

import sys

import numpy as np
from stable_baselines3 import PPO

from demo_rl.finetune.vec import env_class
from demo_rl.maps.generator import generate_map


def main(path: str, gains: list[float], maps: list[str]) -> None:
    model = PPO.load(path, device="cpu")
    for gain in gains:
        times, crashes = [], 0
        for name in maps:
            maze = generate_map(int(name), 1.0, "drone", None) if name.isdigit() else name
            env = env_class("drone")(map=maze)
            obs, _ = env.reset(seed=0)
            while True:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = env.step(np.asarray(action) * gain)
                if terminated or truncated:
                    break
            times.append(info["time_s"] if info["success"] else float("nan"))
            crashes += info["collisions"]
        t = np.array(times)
        print(
            f"gain {gain}: " + " ".join(f"{x:.2f}" for x in t) + f" | mean {np.nanmean(t):.2f} s, {crashes} crashes, "
            f"{int(np.isnan(t).sum())} DNF",
            flush=True,
        )


if __name__ == "__main__":
    main(
        sys.argv[1],
        [float(g) for g in sys.argv[2].split(",")],
        sys.argv[3].split(",") if len(sys.argv) > 3 else list("ABCDE"),
    )
