"""Time per env step of an ensemble against one of its members, side by side in one run.

Usage: python benchmarks/ensemble_step.py [ENSEMBLE.zip] [MAP] [REPEATS]
(defaults: models/car_ensemble.zip, B, 3). Each repeat drives one episode with the first member alone, then one
with the ensemble, on the same map and seed, and prints the wall time per step of each; the last line is the
median ratio. The episodes differ in length (the member and the ensemble drive differently), so the figure is
time per step, which includes the env's physics.
"""

from __future__ import annotations

import statistics
import sys
import time
from typing import Any

from demo_rl.ensemble import PolicyEnsemble
from demo_rl.envs.maze_env import CarMazeEnv
from demo_rl.envs.rollout import ModelAgent
from demo_rl.evaluate.agents import load_agent
from demo_rl.evaluate.rollout import run_episode


def per_step_ms(agent: Any, env: Any) -> tuple[float, int]:
    start = time.perf_counter()
    roll = run_episode(agent, env, 0)
    return (time.perf_counter() - start) / roll.steps * 1e3, roll.steps


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else "models/car_ensemble.zip"
    map_name = sys.argv[2] if len(sys.argv) > 2 else "B"
    repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    env = CarMazeEnv(map=map_name)
    ensemble = load_agent(path, "car", env)
    assert isinstance(ensemble, ModelAgent) and isinstance(ensemble.model, PolicyEnsemble)
    member = ModelAgent(  # the env has no clock of its own: the member gets the ensemble's memory slots
        ensemble.model.members[0],
        previous_action=ensemble.previous_action,
        standstill_time=ensemble.standstill_time,
        standstill_hold=ensemble.standstill_hold,
        standstill_scale=ensemble.standstill_scale,
    )
    ratios = []
    for r in range(repeats):
        one, one_steps = per_step_ms(member, env)
        ens, ens_steps = per_step_ms(ensemble, env)
        ratios.append(ens / one)
        print(f"repeat {r}: member {one:.3f} ms/step ({one_steps} steps), ensemble {ens:.3f} ms/step ({ens_steps})")
    print(f"{len(ensemble.model.members)} members on {map_name}: median ratio {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
