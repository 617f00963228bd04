"""Env throughput: our env beside a straightforward reference loop, measured side by side in one run.

The reference is the same env written the straightforward way (:mod:`demo_rl.bench.reference_env`): pymunk
impulses for the car model, one pymunk ``segment_query_first`` per lidar ray, numpy for the observation. It
produces the same trajectories, so the ratio measures the implementation alone.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from demo_rl.bench.reference_env import ReferenceCarEnv, ReferenceDroneEnv
from demo_rl.envs.base import MazeEnv
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.envs.registration import env_class
from demo_rl.maps.generator import GeneratorConfig, generate_map
from demo_rl.maps.model import MazeMap
from demo_rl.vehicles import VEHICLES

OBSTACLE_COUNTS = (20, 60, 150)


def bench_map(n_obstacles: int, seed: int, vehicle: str) -> MazeMap:
    """A solvable random map with about ``n_obstacles`` obstacles (the arena grows with the count)."""
    side = float(max(40.0, (n_obstacles * 30.0 / 0.22) ** 0.5))
    cfg = GeneratorConfig(
        size=(side, side),
        obstacle_density=0.5,
        large_fraction=0.25,
        concave_fraction=0.2,
        max_obstacles=n_obstacles,
    )
    return generate_map(seed, 1.0, vehicle, cfg)


def measure(env: MazeEnv, steps: int, seed: int) -> float:
    """Steps per second of random actions (resets included, excluded from nothing)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, 2)).astype(np.float32)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def run_env_benchmark(
    steps: int = 3000, repeats: int = 3, seed: int = 0, echo: Callable[[str], None] = print
) -> list[dict[str, Any]]:
    """Run the benchmark and print a table; returns the rows."""
    rows = []
    echo(
        f"single-core env steps/s, random actions, {steps} steps, best of {repeats} "
        f"(python {platform.python_version()})"
    )
    echo(f"{'vehicle':7s} {'obstacles':>9s} {'demo-rl':>9s} {'reference':>10s} {'ratio':>6s}")
    reference_envs: dict[str, type[MazeEnv]] = {
        CarMazeEnv.vehicle: ReferenceCarEnv,
        DroneMazeEnv.vehicle: ReferenceDroneEnv,
    }
    for vehicle in VEHICLES:
        fast_cls, ref_cls = env_class(vehicle), reference_envs[vehicle]
        for n in OBSTACLE_COUNTS:
            m = bench_map(n, seed, vehicle)
            fast, ref = fast_cls(map=m), ref_cls(map=m)
            measure(fast, 200, seed)  # warm-up (numba cache load)
            measure(ref, 200, seed)
            best_fast = best_ref = 0.0
            for r in range(repeats):  # alternate so that machine load hits both alike
                best_fast = max(best_fast, measure(fast, steps, seed + r))
                best_ref = max(best_ref, measure(ref, steps, seed + r))
            row = {
                "vehicle": vehicle,
                "obstacles": len(m.obstacles),
                "steps_per_s": best_fast,
                "reference_steps_per_s": best_ref,
                "ratio": best_fast / best_ref,
            }
            rows.append(row)
            echo(f"{vehicle:7s} {len(m.obstacles):9d} {best_fast:9.0f} {best_ref:10.0f} {row['ratio']:5.1f}×")
    echo("planner (visibility graph + A*, car clearance), ms per plan from scratch, median of 20 random maps:")
    for n in OBSTACLE_COUNTS:
        ms = plan_times(n, seed)
        rows.append({"planner_obstacles": n, "plan_ms_median": float(np.median(ms)), "plan_ms_max": float(np.max(ms))})
        echo(f"  ~{n:3d} obstacles: median {np.median(ms):6.2f} ms, max {np.max(ms):6.2f} ms")
    return rows


def plan_times(n_obstacles: int, seed: int, maps: int = 20) -> list[float]:
    """Milliseconds per plan on ``maps`` random maps of about ``n_obstacles`` obstacles (car clearance)."""
    from demo_rl.planning.planner import plan_path
    from demo_rl.vehicles import CAR, STEERED

    out = []
    for k in range(maps):
        m = bench_map(n_obstacles, seed + 100 + k, STEERED)
        plan_path(m, CAR.planning_clearance)  # warm (numba cache)
        t0 = time.perf_counter()
        plan_path(m, CAR.planning_clearance)
        out.append(1000 * (time.perf_counter() - t0))
    return out
