"""``demo-rl bench eval``: the batched evaluator against the one-at-a-time loop, on the same held-out maps.

For a shipped model (``models/car.zip`` by default) and for a failing agent (a freshly initialised PPO policy of
the same vehicle, which drives every map to the time limit), both in one run: the wall time of the held-out
evaluation (100 maps at difficulty 1.0 drawn from seed 20,000,000, the ablations' protocol) run as before the
batched evaluator (episode by episode, SB3's float32 ``predict`` for one observation per step) and run by
:func:`demo_rl.agents.evaluator.run_spec` (every episode side by side, one exact forward pass per step for the
batch), their ratio, and how many episodes ended the same (success, time, crashes: the float32 and the exact
pass round differently, see docs/evaluation.md). Both include building the envs, drawing the maps and planning
their checkpoints.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demo_rl.agents.spec import HELD_OUT_SEED, EvaluationSpec


@dataclass(frozen=True)
class EvalTiming:
    """One agent's two evaluations of the same episodes."""

    agent: str
    episodes: int
    one_at_a_time_s: float
    batched_s: float
    success_rate: float
    env_steps: int
    same_outcomes: int

    @property
    def ratio(self) -> float:
        """How many times faster the batched evaluation was."""
        return self.one_at_a_time_s / self.batched_s


class Float32Model:
    """A model as earlier versions drove it: SB3's float32 ``predict`` of one observation per step (it hides the
    torch policy, so :class:`~demo_rl.agents.batched.ExactForward` asks ``predict`` row by row)."""

    def __init__(self, model: Any) -> None:
        self._model = model
        self.card = getattr(model, "card", None)
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        """The model's own ``predict``."""
        return self._model.predict(obs, state, episode_start, deterministic)


def _outcome(r: Any) -> tuple[bool, float, int]:
    return (bool(r.info["success"]), float(r.info["time_s"]), int(r.info["collisions"]))


def time_agent(
    label: str,
    old_agent: Any,
    make_agent: Callable[[], Any],
    spec: EvaluationSpec,
    vehicle: str,
    workers: int | None = None,
) -> EvalTiming:
    """Evaluate ``old_agent`` on ``spec`` one episode at a time in this process (a user's loop), then
    ``make_agent()`` batched across ``workers`` processes (None: the evaluator's default); time both."""
    import torch as th

    from demo_rl.agents.evaluator import episode_tasks, make_env, run_episode, run_spec

    th.set_num_threads(1)
    t0 = time.perf_counter()
    single = []
    for task in episode_tasks(spec, vehicle, map_cache=None):
        env = make_env(spec, vehicle, task)
        single.append(run_episode(old_agent, env, task.reset_seed, trace=False))
        env.close()
    t1 = time.perf_counter()
    # No map cache: each side, and each agent, generates and plans every map (the same work on both sides).
    episodes = run_spec(spec, vehicle, make_agent(), workers=workers, map_cache=None)
    t2 = time.perf_counter()
    batch = [ep.rollout for ep in episodes]
    for ep in episodes:
        ep.close()
    return EvalTiming(
        agent=label,
        episodes=len(batch),
        one_at_a_time_s=t1 - t0,
        batched_s=t2 - t1,
        success_rate=sum(r.info["success"] for r in batch) / len(batch),
        env_steps=sum(r.steps for r in batch),
        same_outcomes=sum(_outcome(a) == _outcome(b) for a, b in zip(single, batch, strict=True)),
    )


def fresh_policy(vehicle: str, seed: int) -> Any:
    """A freshly initialised PPO policy (demo-rl's PPO defaults, torch seeded with ``seed``)."""
    import torch as th

    from demo_rl.envs.registration import env_class
    from demo_rl.policies.loader import build_policy
    from demo_rl.policies.ppo import PPOConfig

    env = env_class(vehicle)(map=None)
    th.manual_seed(seed)
    policy = build_policy(PPOConfig(), env.observation_space, env.action_space)
    policy.set_training_mode(False)
    env.close()
    return policy


def run_eval_benchmark(
    model: str | Path = "models/car.zip",
    maps: int = 100,
    difficulty: float = 1.0,
    seed: int = HELD_OUT_SEED,
    *,
    fresh: bool = True,
    workers: int | None = None,
    echo: Callable[[str], None] = print,
) -> list[EvalTiming]:
    """Time the evaluation of ``model`` and of a fresh PPO policy of its vehicle on ``maps`` held-out maps, one at
    a time and batched (across ``workers`` processes; None: the evaluator's default, the available cores), side
    by side; print a table and return the rows. Before any timing, one map is generated and planned off the
    held-out seeds, so that neither side pays numba's compilation (or its cache's loading).

    Raises:
        ModelError: a model that cannot be loaded.
    """
    from demo_rl.agents import ModelAgent, agent_for
    from demo_rl.config import project_file
    from demo_rl.envs.registration import env_class
    from demo_rl.policies.ensemble import load_model

    path = project_file(model)
    loaded = load_model(path)
    vehicle = loaded.card.vehicle
    probe = env_class(vehicle)(map=None)
    agent_for(loaded, vehicle, probe, str(path))  # fails before any timing if it does not fit
    probe.close()
    spec = EvaluationSpec(random_maps=maps, difficulty=difficulty, seed=seed, random_draw="reset-seed")
    from demo_rl.agents.evaluator import default_workers

    n_workers = default_workers() if workers is None else workers
    _warm_up(vehicle, difficulty)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    echo(f"bench eval: {vehicle}, {spec.describe()}; torch threads 1")
    echo(f"  one at a time: 1 process; batched: {n_workers} worker process(es); load average {load}")
    env = env_class(vehicle)(map=None)
    makers: list[tuple[str, Any, Callable[[], Any]]] = [
        (
            path.name,
            agent_for(Float32Model(loaded), vehicle, env, str(path)),
            lambda: agent_for(loaded, vehicle, env, str(path)),
        )
    ]
    if fresh:
        policy = fresh_policy(vehicle, seed=0)
        makers.append(("fresh PPO policy", ModelAgent(Float32Model(policy)), lambda: ModelAgent(policy)))
    rows = []
    for label, old, make in makers:
        row = time_agent(label, old, make, spec, vehicle, n_workers)
        rows.append(row)
        echo(_line(row))
    env.close()
    return rows


def _warm_up(vehicle: str, difficulty: float) -> None:
    """Reset an env on a map drawn off the held-out seeds: numba's kernels compiled or loaded before timing."""
    from demo_rl.envs.registration import env_class

    env = env_class(vehicle)(map=None, difficulty=difficulty)
    env.reset(seed=1)
    env.step(env.action_space.sample() * 0)
    env.close()


def _line(r: EvalTiming) -> str:
    return (
        f"{r.agent:>18}: one at a time {r.one_at_a_time_s:7.1f} s, batched {r.batched_s:6.1f} s, "
        f"{r.ratio:5.1f}x; success {r.success_rate:.0%}, {r.env_steps:,} env steps; "
        f"{r.same_outcomes}/{r.episodes} episodes ended the same"
    )
