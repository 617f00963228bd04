"""The sweep behind demo-rl's PPO defaults: PPO from scratch on random car maps at difficulty 0.1, 200k env
steps, then deterministic success on 30 held-out maps (the protocol of ``demo-rl bench train --learning-steps``).

    python benchmarks/ppo_sweep.py NAME:SEED,NAME:SEED,... [--steps 200000] [--workers 2] >> results.jsonl

One JSON line per run: name, seed, steps, wall (s, shared machine: compare only within one sweep), success.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from multiprocessing import Pool
from typing import Any

BASE = dict(n_envs=16, n_steps=256, batch_size=1024, n_epochs=5, log_std_init=-0.5)
"""The defaults before the sweep (6× SB3's throughput, but little learning)."""

CONFIGS: dict[str, tuple[dict[str, Any], float]] = {
    # name: (PPOConfig fields over BASE, env progress_reward); names ending in "stall" also get the fine-tuning
    # envs' stall limit (FinetuneConfig.stall_timeout_s / stall_penalty)
    "old-defaults": ({}, 0.0),
    "e16s128b256x10": (dict(n_steps=128, batch_size=256, n_epochs=10), 0.0),
    "e16s128b512x10lr6": (dict(n_steps=128, batch_size=512, n_epochs=10, learning_rate=6e-4), 0.0),
    "e16s256b512x10": (dict(n_steps=256, batch_size=512, n_epochs=10), 0.0),
    "std0": (dict(n_steps=128, batch_size=256, n_epochs=10, log_std_init=0.0), 0.0),
    "std0n64": (dict(n_steps=128, batch_size=256, n_epochs=10, log_std_init=0.0, net_arch=(64, 64)), 0.0),
    "std0b512": (dict(n_steps=256, batch_size=512, n_epochs=10, log_std_init=0.0), 0.0),
    "std0lr1e3": (dict(n_steps=128, batch_size=256, n_epochs=10, log_std_init=0.0, learning_rate=1e-3), 0.0),
    "std0b128": (dict(n_steps=128, batch_size=128, n_epochs=10, log_std_init=0.0), 0.0),
    "e8b128": (dict(n_envs=8, n_steps=256, batch_size=128, n_epochs=10, log_std_init=0.0), 0.0),
    "b64": (dict(n_steps=128, batch_size=64, n_epochs=10, log_std_init=0.0), 0.0),
    "b64pr": (dict(n_steps=128, batch_size=64, n_epochs=10, log_std_init=0.0), 0.1),
    "pr01": (dict(n_steps=128, batch_size=128, n_epochs=10, log_std_init=0.0), 0.1),
    "pr03": (dict(n_steps=128, batch_size=128, n_epochs=10, log_std_init=0.0), 0.3),
    "pr03stall": (dict(n_steps=128, batch_size=128, n_epochs=10, log_std_init=0.0), 0.3),
    "b256pr03stall": (dict(n_steps=128, batch_size=256, n_epochs=10, log_std_init=0.0), 0.3),
    "b256x6pr03stall": (dict(n_steps=128, batch_size=256, n_epochs=6, log_std_init=0.0), 0.3),
}
"""``sb3`` (not listed) is SB3's PPO with its defaults on one env and the paper's reward; ``sb3pr03stall`` the same
on the fine-tuning envs (progress reward 0.3, stall limit)."""


def run(job: tuple[str, int, int]) -> dict[str, Any]:
    name, seed, steps = job
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.bench.train_speed import evaluate_success
    from demo_rl.finetune.config import FinetuneConfig
    from demo_rl.finetune.vec import env_class
    from demo_rl.policy import PPOConfig, make_ppo

    th.set_num_threads(1)
    cls = env_class("car")
    if name in ("sb3", "sb3pr03stall"):
        opts = {} if name == "sb3" else FinetuneConfig().train_env_options()
        venv = DummyVecEnv([lambda: cls(map=None, difficulty=0.1, **opts)])
        venv.seed(seed)
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)
    else:
        fields, shaping = CONFIGS[name]
        cfg = replace(PPOConfig(), **{**BASE, **fields})
        # the fine-tuning envs' options with this entry's shaping, and the stall limit only for the "stall" entries
        opts = replace(FinetuneConfig(), progress_reward=shaping).train_env_options()
        if not name.endswith("stall"):
            opts.update(stall_timeout_s=0.0, stall_penalty=0.0)
        venv = DummyVecEnv([lambda: cls(map=None, difficulty=0.1, **opts) for _ in range(cfg.n_envs)])
        venv.seed(seed)
        model = make_ppo(cfg, venv, seed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    out = {
        "name": name,
        "seed": seed,
        "steps": steps,
        "wall": wall,
        "success": evaluate_success(model, "car", 0.1, 30, seed),
    }
    print(json.dumps(out), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("jobs", help="NAME:SEED,... (names: sb3, sb3pr03stall, " + ", ".join(CONFIGS) + ")")
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    jobs = [(j.split(":")[0], int(j.split(":")[1]), a.steps) for j in a.jobs.split(",")]
    with Pool(a.workers) as pool:
        list(pool.imap_unordered(run, jobs))


if __name__ == "__main__":
    main()
