"""Training throughput: demo-rl's default fine-tuning configuration beside SB3 PPO's defaults, in one run.

Both train PPO from scratch on the same env (random car maps at a fixed difficulty, DummyVecEnv) for the same
number of env steps; the measurement alternates between them so that load on the machine hits both alike.
Optionally (``learning_steps``) both then train longer from scratch, once per seed (``learning_seeds``), and are
evaluated on the same held-out random maps, to show whether the faster configuration learns as much per env step
(single seeds differ a lot: 0 % and 67 % after 200k steps happen with one configuration). demo-rl's default
configuration trains with the fine-tuning envs' options (``progress_reward`` shaping and the ``stall_timeout_s`` limit);
SB3's defaults train on the paper's task, and once more with the same options ("sb3-default+shaping") to separate
the two effects.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

from demo_rl.envs.config import ObservationConfig
from demo_rl.finetune.config import FinetuneConfig
from demo_rl.policies.ppo import PPOConfig
from demo_rl.vehicles import DEFAULT_VEHICLE

ONE_THREAD = "sb3-default/1-thread"
"""SB3's defaults again, on one torch thread (measured beside the others when torch has more than one)."""
EVAL_SEED_OFFSET = 10_000_000
"""Evaluation maps come from seeds this far above the training seeds (disjoint)."""


def _make(config: str, vehicle: str, difficulty: float, seed: int) -> Any:
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.registration import env_class
    from demo_rl.finetune.ppo import DemoPPO
    from demo_rl.finetune.vec import LeanDummyVecEnv
    from demo_rl.policies.ppo import make_ppo

    cls = env_class(vehicle)
    # the paper's task for SB3's defaults; the fine-tuning envs' shaping and stall limit for the others, all on the
    # paper's observation (the recorded figures predate the standstill clock; it costs one float per step)
    paper = dataclasses.replace(FinetuneConfig(), observation=ObservationConfig())
    options: dict[str, Any] = {} if config == "sb3-default" else paper.train_env_options()

    def make() -> gym.Env:
        return cls(map=None, difficulty=difficulty, **options)

    fns: list[Callable[[], gym.Env]] = [make] * PPOConfig().n_envs
    if config.startswith("sb3-default"):
        venv = DummyVecEnv(fns[:1])
        venv.seed(seed)
        return PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)
    # what `demo-rl finetune` builds from scratch: its vec env, its PPO class, the default PPOConfig
    lean = LeanDummyVecEnv(fns)
    lean.seed(seed)
    return make_ppo(PPOConfig(), lean, seed, algo=DemoPPO)


def _learn(model: Any, steps: int, threads: int) -> float:
    import torch as th

    th.set_num_threads(threads)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return time.perf_counter() - t0


def evaluate_success(model: Any, vehicle: str, difficulty: float, episodes: int, seed: int) -> float:
    """Deterministic success rate on ``episodes`` held-out random maps (drawn at reset from seed
    ``EVAL_SEED_OFFSET + 1000 · seed + k``), in one batch."""
    from demo_rl.agents.batched import ModelBatch
    from demo_rl.agents.evaluator import run_spec
    from demo_rl.agents.spec import EvaluationSpec

    spec = EvaluationSpec(
        random_maps=episodes, difficulty=difficulty, seed=EVAL_SEED_OFFSET + seed * 1000, random_draw="reset-seed"
    )
    wins = sum(int(ep.rollout.info["success"]) for ep in run_spec(spec, vehicle, ModelBatch(model)))
    return wins / episodes


def run_train_benchmark(
    steps: int = 50_000,
    repeats: int = 2,
    vehicle: str = DEFAULT_VEHICLE,
    difficulty: float = 0.1,
    seed: int = 0,
    learning_steps: int = 0,
    learning_seeds: int = 3,
    eval_episodes: int = 30,
    echo: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Measure env steps/s of both configurations (and optionally learning per step); print a summary."""
    import torch as th

    default_threads = th.get_num_threads()
    models = {
        "sb3-default": _make("sb3-default", vehicle, difficulty, seed),
        "demo-rl": _make("demo-rl", vehicle, difficulty, seed),
    }
    threads = {"sb3-default": default_threads, "demo-rl": PPOConfig().torch_threads}
    if default_threads != 1:  # SB3's defaults on one thread too: on a busy machine its threads starve first
        models[ONE_THREAD] = _make("sb3-default", vehicle, difficulty, seed)
        threads[ONE_THREAD] = 1
    for name, m in models.items():  # warm-up: first rollout, numba caches
        _learn(m, 4096, threads[name])
    fps: dict[str, list[float]] = {k: [] for k in models}
    for _ in range(repeats):
        for name, m in models.items():
            dt = _learn(m, steps, threads[name])
            fps[name].append(steps / dt)
    best = {k: max(v) for k, v in fps.items()}
    echo(
        f"end-to-end PPO training, {vehicle} at difficulty {difficulty}, {steps} env steps per measurement, "
        f"best of {repeats} (alternating)"
    )
    d = PPOConfig()
    echo(
        f"  sb3-default  (1 env, n_steps 2048, batch 64, 10 epochs, 64×64, {default_threads} torch threads): "
        f"{best['sb3-default']:7.0f} steps/s"
    )
    echo(
        f"  demo-rl      ({d.n_envs} envs, n_steps {d.n_steps}, batch {d.batch_size}, {d.n_epochs} epochs, "
        f"{'×'.join(map(str, d.net_arch))}, {d.torch_threads} thread): {best['demo-rl']:7.0f} steps/s"
    )
    ratio = best["demo-rl"] / best["sb3-default"]
    echo(f"  ratio: {ratio:.2f}×")
    result: dict[str, Any] = {"steps_per_s": best, "all": fps, "ratio": ratio}
    if ONE_THREAD in best:
        result["ratio_one_thread"] = best["demo-rl"] / best[ONE_THREAD]
        echo(
            f"  (sb3-default on 1 torch thread: {best[ONE_THREAD]:7.0f} steps/s; demo-rl at "
            f"{result['ratio_one_thread']:.2f}× that)"
        )
    if learning_steps > 0:
        names = ["sb3-default", "demo-rl", "sb3-default+shaping"]
        succ: dict[str, dict[str, Any]] = {name: {"success": [], "wall_s": []} for name in names}
        threads["sb3-default+shaping"] = default_threads
        for k in range(learning_seeds):
            for name in names:
                m = _make(name, vehicle, difficulty, seed + k)
                succ[name]["wall_s"].append(_learn(m, learning_steps, threads[name]))
                succ[name]["success"].append(evaluate_success(m, vehicle, difficulty, eval_episodes, seed + k))
        for v in succ.values():
            v["mean_success"] = float(sum(v["success"]) / len(v["success"]))
        echo(
            f"learning per step: after {learning_steps} env steps from scratch, success on {eval_episodes} "
            f"held-out maps per seed, seeds {seed}..{seed + learning_seeds - 1}:"
        )
        for name, v in succ.items():
            each = ", ".join(f"{x:.2f}" for x in v["success"])
            echo(f"  {name:20s} mean {v['mean_success']:.2f}  ({each}); {sum(v['wall_s']):.0f} s of training")
        result["learning"] = succ

    return result
