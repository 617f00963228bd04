"""How close the heuristic drivers are to the lower bound: one driver setting per line, on the built-in maps A–E
and the 50 validation maps (difficulty 1.0, seeds 20,000,000 + i), with the ratio to the lower bound.

Usage: ``python benchmarks/heuristic_sweep.py VEHICLE 'JSON list of driver settings' [N_MAPS]``, e.g.
``python benchmarks/heuristic_sweep.py drone '[{}, {"accel_budget": 1.0}]'``. ``{}`` is the default driver.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from demo_rl.drivers import CarDriverConfig, DroneDriverConfig, make_driver
from demo_rl.evaluate.evaluation import EvaluationConfig, MapTask, make_env, map_tasks
from demo_rl.evaluate.records import ratio
from demo_rl.evaluate.rollout import run_episode

EVAL_SEED = 10_000_000
"""``--seed`` of the validation maps: their generator seeds are 20,000,000 + i (the evaluation offset is added)."""


def episode(vehicle: str, config: Any, task: MapTask, seed: int) -> tuple[bool, float, int]:
    """(finished, time s, crashes) of the driver with ``config`` on ``task``."""
    env = make_env(vehicle, task.maze_map, 0, False)
    driver = make_driver("heuristic", vehicle, env, config=config)
    info = run_episode(driver, env, seed).info
    env.close()
    return bool(info["success"]), float(info["time_s"]), int(info["collisions"])


def main(vehicle: str, settings: list[dict[str, Any]], n_maps: int) -> None:
    named = map_tasks(EvaluationConfig(vehicle=vehicle, maps=("A", "B", "C", "D", "E")))
    val = map_tasks(EvaluationConfig(vehicle=vehicle, random_maps=n_maps, difficulty=1.0, seed=EVAL_SEED))
    cls = DroneDriverConfig if vehicle == "drone" else CarDriverConfig
    for kw in settings:
        cfg = cls(**kw)
        cells = []
        for task in named:
            ok, t, crashes = episode(vehicle, cfg, task, EVAL_SEED)
            cells.append(
                f"{task.maze_map.name} {t:.2f} s {ratio(t, task.lower_bound_s):.2f}×LB {crashes} crashes"
                if ok
                else f"{task.maze_map.name} DNF"
            )
        runs = [(episode(vehicle, cfg, t, int(t.map_seed or 0)), t.lower_bound_s) for t in val]
        done = [(t, ratio(t, lb)) for (ok, t, _), lb in runs if ok]
        mean_t, mean_r = (np.mean([d[0] for d in done]), np.mean([d[1] for d in done])) if done else (np.nan, np.nan)
        print(
            f"{json.dumps(kw)} | "
            + " | ".join(cells)
            + f" | validation {len(done)}/{n_maps}, {mean_t:.2f} s, {mean_r:.2f}×LB",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 50)
