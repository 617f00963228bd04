"""Inference time of the shipped agents: is each well inside the recording page's 50 ms tick?

``demo-rl watch`` and ``record --assist`` ask the agent for an action at every env step, in the loop thread
that also steps the env and updates the page; at 4× playback a tick holds four steps (and a ghost's four).
This drives each agent on built-in maps as the loop does (one observation at a time, deterministic) and times
``agent.act`` per step, the env step beside it, and the agent's reset (the heuristic plans its route there).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from demo_rl.vehicles import VEHICLES

SHIPPED_AGENTS: tuple[tuple[str, str], ...] = tuple(
    (agent, vehicle)
    for vehicle in VEHICLES
    for agent in (f"models/{vehicle}.zip", f"models/baselines/{vehicle}_ppo.zip", "heuristic")
)
"""The agents measured: the four shipped models and the heuristic driver of each vehicle."""
TICK_MS = 50.0
"""The loop's tick at 20 Hz (ms)."""


def time_agent(spec: str, vehicle: str, maps: Sequence[str], steps: int, seed: int = 0) -> dict[str, Any]:
    """Drive ``spec`` on each of ``maps`` for at most ``steps`` steps; per-step times in ms."""
    import gymnasium

    from demo_rl.agents import load_agent
    from demo_rl.envs.registration import ENV_IDS

    env = gymnasium.make(ENV_IDS[vehicle], map=maps[0])
    agent = load_agent(spec, vehicle, env)
    act_ms: list[float] = []
    env_ms: list[float] = []
    reset_ms: list[float] = []
    try:
        for name in maps:
            env.unwrapped.set_task(map=name)  # type: ignore[attr-defined]
            obs, _ = env.reset(seed=seed)
            t0 = time.perf_counter()
            agent.reset(env)
            reset_ms.append((time.perf_counter() - t0) * 1e3)
            for _ in range(steps):
                t0 = time.perf_counter()
                action = agent.act(obs, env)
                t1 = time.perf_counter()
                obs, _, terminated, truncated, _ = env.step(np.clip(action, -1, 1))
                t2 = time.perf_counter()
                act_ms.append((t1 - t0) * 1e3)
                env_ms.append((t2 - t1) * 1e3)
                if terminated or truncated:
                    break
    finally:
        env.close()
    a = np.asarray(act_ms)
    return {
        "agent": spec,
        "vehicle": vehicle,
        "steps": len(a),
        "act_mean_ms": float(a.mean()),
        "act_p99_ms": float(np.percentile(a, 99)),
        "act_max_ms": float(a.max()),
        "env_mean_ms": float(np.mean(env_ms)),
        "reset_mean_ms": float(np.mean(reset_ms)),
    }


def run_agent_benchmark(
    maps: Sequence[str] = ("A", "B", "C"), steps: int = 1000, echo: Callable[[str], None] = print
) -> list[dict[str, Any]]:
    """Time every shipped agent (found with :func:`demo_rl.config.project_file`) and print a table; returns the
    rows."""
    import torch as th

    from demo_rl.config import project_file

    echo(
        f"agent inference per env step, maps {', '.join(maps)}, up to {steps} steps each (python "
        f"{platform.python_version()}, torch {th.__version__}, {th.get_num_threads()} thread(s)); tick {TICK_MS:g} ms"
    )
    echo(f"{'agent':<32}{'act mean':>10}{'p99':>8}{'max':>8}{'env step':>10}{'reset':>9}   (ms)")
    rows = []
    for spec, vehicle in SHIPPED_AGENTS:
        path = spec if spec == "heuristic" else str(project_file(spec))
        row = time_agent(path, vehicle, maps, steps)
        row["agent"] = spec if spec != "heuristic" else f"heuristic {vehicle}"
        rows.append(row)
        echo(
            f"{row['agent']:<32}{row['act_mean_ms']:>10.2f}{row['act_p99_ms']:>8.2f}{row['act_max_ms']:>8.1f}"
            f"{row['env_mean_ms']:>10.2f}{row['reset_mean_ms']:>9.0f}"
        )
    return rows


__all__ = ["SHIPPED_AGENTS", "TICK_MS", "run_agent_benchmark", "time_agent"]
