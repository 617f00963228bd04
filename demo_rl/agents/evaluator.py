"""The batched evaluator: every episode of an evaluation at once, envs stepped side by side.

:func:`~demo_rl.envs.rollout.run_batch` (the one episode loop, kept with the envs so that the reference's
builder below this layer drives through it too) resets one env per episode, asks the
:class:`~demo_rl.envs.rollout.BatchAgent` once per step for the actions of every live episode (a learnt model: one
forward pass), steps each env, and retires the episodes that end. :func:`run_spec` does it for an
:class:`~demo_rl.agents.spec.EvaluationSpec`: its episodes in the spec's order (named maps, then random maps;
episodes of a map in order), each with its task and its env.

A heuristic driver, the human model and the reference act per env exactly as alone, and learnt models act
through the exact forward pass (:class:`~demo_rl.agents.batched.ExactForward`), so a batch of episodes gives the
records one episode at a time gives (``tests/agents/test_evaluator.py`` checks it episode by episode).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from demo_rl.agents.batched import BatchAgent, ModelBatch, PerEnvAgents, ResidualBatch, batched
from demo_rl.agents.spec import EvaluationSpec
from demo_rl.envs.config import MazeEnvConfig, ObservationConfig
from demo_rl.envs.mapcache import MAP_CACHE, MapCache
from demo_rl.envs.rollout import FrameHook, Rollout, run_batch
from demo_rl.envs.rollout import run_episode as envs_run_episode
from demo_rl.errors import ConfigError, DemoRLError
from demo_rl.maps.model import MazeMap


@dataclass(frozen=True)
class EpisodeTask:
    """One episode of a spec: its map and its reset seed."""

    maze_map: MazeMap | None
    """The map (named or generated); None: the env draws it at its reset (``random_draw="reset-seed"``)."""
    reset_seed: int
    """The ``env.reset`` seed."""
    episode: int
    """The episode's index on its map."""
    map_index: int
    """The map's index in the spec (named maps first)."""
    map_seed: int | None = None
    """The seed a random map was generated from (None for a named map or a drawn one)."""
    difficulty: float | None = None
    """A random map's difficulty (None for a named map)."""


@dataclass
class Episode:
    """What an episode of a spec produced: its task, its map, its rollout and, for an episode run in this process,
    its env (after the episode)."""

    task: EpisodeTask
    env: gym.Env[Any, Any] | None
    """The episode's env; None for an episode a worker process ran (see :func:`run_spec`'s ``workers``)."""
    rollout: Rollout
    maze_map: MazeMap
    """The map the episode ran on."""
    time_limit_s: float
    """The episode's time limit (simulated seconds)."""

    def close(self) -> None:
        """Close the env, if this process holds it."""
        if self.env is not None:
            self.env.close()


def default_workers() -> int:
    """How many processes :func:`run_spec` splits an evaluation across by default: the cores this process may run
    on, or 1 inside a worker process already (an ablation's parallel cells)."""
    import multiprocessing as mp
    import os

    if mp.parent_process() is not None:
        return 1
    return max(1, len(os.sched_getaffinity(0)))


def episode_tasks(spec: EvaluationSpec, vehicle: str, map_cache: MapCache | None = MAP_CACHE) -> list[EpisodeTask]:
    """The spec's episodes in order; named maps are resolved here (raising MapError for a bad one), random maps of
    ``random_draw="map-seed"`` generated here (through ``map_cache`` unless it is None)."""
    from demo_rl.maps.builtin import resolve_map
    from demo_rl.maps.generator import GeneratorConfig, generate_map

    tasks: list[EpisodeTask] = []
    for k, name in enumerate(spec.maps):
        m = resolve_map(name)
        tasks += [EpisodeTask(m, spec.seed + j, j, k) for j in range(spec.episodes)]
    gen = GeneratorConfig(serpentine_fraction=spec.serpentine_fraction) if spec.serpentine_fraction else None
    for i in range(spec.random_maps):
        k = len(spec.maps) + i
        if spec.random_draw == "reset-seed":
            tasks.append(EpisodeTask(None, spec.seed + i, 0, k, difficulty=spec.difficulty))
            continue
        s = spec.seed + i
        m = (
            generate_map(s, spec.difficulty, vehicle, gen)
            if map_cache is None
            else map_cache.generated(s, spec.difficulty, vehicle, gen)[0]
        )
        tasks += [EpisodeTask(m, s + j, j, k, s, spec.difficulty) for j in range(spec.episodes)]
    return tasks


def make_env(
    spec: EvaluationSpec,
    vehicle: str,
    task: EpisodeTask,
    observation: ObservationConfig | None = None,
    *,
    render: bool = False,
    map_cache: MapCache | None = None,
) -> gym.Env[Any, Any]:
    """The env of one episode of ``spec``; with ``map_cache`` its resets look maps and plans up there."""
    from demo_rl.envs.registration import env_class

    config = _env_config(spec, observation or ObservationConfig(), task.maze_map is None)
    render_mode = "rgb_array" if render else None
    env = env_class(vehicle)(map=task.maze_map, render_mode=render_mode, config=config)
    env.unwrapped.map_cache = map_cache  # type: ignore[attr-defined]
    return env


@functools.lru_cache(maxsize=16)
def _env_config(spec: EvaluationSpec, observation: ObservationConfig, drawn: bool) -> MazeEnvConfig:
    """The env configuration of the episodes of ``spec`` (``drawn``: the env draws the map at its reset), made
    once for all of them (frozen, so shared)."""
    from demo_rl.config import replace_from_dict

    kw: dict[str, Any] = {
        "time_limit_s": spec.time_limit_s,
        "observation": observation,
        "unexpected_obstacles": spec.unexpected_obstacles,
        "stall_timeout_s": spec.stall_s,
    }
    if drawn:  # the env draws the map at its reset: from the spec's difficulty and generator
        kw["difficulty"] = spec.difficulty
        if spec.serpentine_fraction:
            from demo_rl.maps.generator import GeneratorConfig

            kw["generator"] = GeneratorConfig(serpentine_fraction=spec.serpentine_fraction)
    return replace_from_dict(MazeEnvConfig(), kw, where="the evaluation's env")


def run_spec(
    spec: EvaluationSpec,
    vehicle: str,
    agent: Any,
    *,
    observation: ObservationConfig | None = None,
    trace: Callable[[EpisodeTask], bool] | None = None,
    on_done: Callable[[Episode], None] | None = None,
    tasks: list[EpisodeTask] | None = None,
    workers: int | None = None,
    map_cache: MapCache | None = MAP_CACHE,
) -> list[Episode]:
    """Run every episode of ``spec`` with ``agent`` (an agent, made a :class:`BatchAgent` by
    :func:`~demo_rl.agents.batched.batched`, or a BatchAgent) in one batch; episodes in the spec's order.

    Args:
        observation: the envs' observation (None: the default).
        trace: which episodes keep their positions and drive signal (plots); default none.
        on_done: called with each episode as it ends (progress lines); the episodes of worker processes are
            reported as their worker finishes.
        tasks: the spec's :func:`episode_tasks`, if the caller has them already (their maps are generated once).
        workers: processes to split the episodes across (None: :func:`default_workers`). Episodes are
            independent and the agents act per episode exactly as alone (the exact forward pass does not depend
            on the batch), so the records do not depend on it. Worker ``k > 0`` is a forked copy of this process
            running every ``workers``-th episode from ``k`` (its episodes come back without their env); this
            process runs its own share meanwhile. A traced evaluation (plots need the envs) runs in one process.
        map_cache: where the envs look up generated maps and plans (None: each env generates and plans its own).
            The process's cache by default, so that a second evaluation on the same maps finds them; workers
            return what they added to it, which this process keeps, so the next evaluation's workers inherit it.
    """
    if tasks is None:
        tasks = episode_tasks(spec, vehicle, map_cache)
    n_workers = default_workers() if workers is None else workers
    if n_workers < 1:
        raise ConfigError(f"workers must be at least 1, got {n_workers}")
    n_workers = 1 if trace is not None else min(n_workers, len(tasks))
    if n_workers == 1:
        everything = list(range(len(tasks)))
        return _run_here(spec, vehicle, agent, tasks, everything, observation, trace, on_done, map_cache)
    return _run_forked(spec, vehicle, agent, tasks, n_workers, observation, on_done, map_cache)


def _run_here(
    spec: EvaluationSpec,
    vehicle: str,
    agent: Any,
    tasks: list[EpisodeTask],
    share: list[int],
    observation: ObservationConfig | None,
    trace: Callable[[EpisodeTask], bool] | None,
    on_done: Callable[[Episode], None] | None,
    map_cache: MapCache | None,
) -> list[Episode]:
    """The episodes ``share`` of ``tasks``, batched in this process."""
    mine = [tasks[i] for i in share]
    envs = [make_env(spec, vehicle, t, observation, map_cache=map_cache) for t in mine]
    keep = [bool(trace(t)) for t in mine] if trace is not None else None

    def episode(i: int, roll: Rollout) -> Episode:
        env = envs[i]
        return Episode(mine[i], env, roll, env.unwrapped.maze_map, spec.time_limit_s)  # type: ignore[attr-defined]

    done_hook = None if on_done is None else (lambda i, roll: on_done(episode(i, roll)))
    rolls = run_batch(as_batch_agent(agent), envs, [t.reset_seed for t in mine], trace=keep, on_done=done_hook)
    return [episode(i, r) for i, r in enumerate(rolls)]


def _run_forked(
    spec: EvaluationSpec,
    vehicle: str,
    agent: Any,
    tasks: list[EpisodeTask],
    n_workers: int,
    observation: ObservationConfig | None,
    on_done: Callable[[Episode], None] | None,
    map_cache: MapCache | None,
) -> list[Episode]:
    """Every ``n_workers``-th episode from ``k`` in forked worker ``k`` (``k > 0``), the rest here; the maps and
    plans the workers made join ``map_cache``."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")  # the worker inherits the agent and the tasks: nothing is pickled but results
    children = []
    for k in range(1, n_workers):
        receive, send = ctx.Pipe(duplex=False)
        share = list(range(k, len(tasks), n_workers))
        args = (send, spec, vehicle, agent, tasks, share, observation, map_cache)
        proc = ctx.Process(target=_worker, args=args, daemon=True)
        proc.start()
        send.close()
        children.append((receive, proc, share))
    out: list[Episode | None] = [None] * len(tasks)
    share0 = list(range(0, len(tasks), n_workers))
    mine = _run_here(spec, vehicle, agent, tasks, share0, observation, None, on_done, map_cache)
    for i, ep in zip(share0, mine, strict=True):
        out[i] = ep
    for receive, proc, share in children:
        try:
            status, payload = receive.recv()
        except EOFError:
            status, payload = "error", DemoRLError(f"an evaluation worker died (exit code {proc.exitcode})")
        proc.join()
        if status != "ok":
            raise payload
        results, made = payload
        if map_cache is not None:
            map_cache.add(made)
        for i, (roll, maze_map) in zip(share, results, strict=True):
            ep = out[i] = Episode(tasks[i], None, roll, maze_map, spec.time_limit_s)
            if on_done is not None:
                on_done(ep)
    return [ep for ep in out if ep is not None]


def _worker(
    send: Any,
    spec: EvaluationSpec,
    vehicle: str,
    agent: Any,
    tasks: list[EpisodeTask],
    share: list[int],
    observation: ObservationConfig | None,
    map_cache: MapCache | None,
) -> None:
    """A worker process: its share of the episodes, sent back as (rollout, map) pairs with the map cache's new
    entries, or the error."""
    try:
        import torch as th

        th.set_num_threads(1)
        if map_cache is not None:
            map_cache.take_new()  # the parent's own additions are the parent's already
        episodes = _run_here(spec, vehicle, agent, tasks, share, observation, None, None, map_cache)
        made = map_cache.take_new() if map_cache is not None else []
        send.send(("ok", ([(ep.rollout, ep.maze_map) for ep in episodes], made)))
    except BaseException as exc:  # reported to the parent, which raises
        error = exc if isinstance(exc, DemoRLError) else DemoRLError(f"an evaluation worker failed: {exc!r}")
        send.send(("error", error))
    finally:
        send.close()


def as_batch_agent(agent: Any) -> BatchAgent:
    """``agent`` if it already acts for batches (``act(slots, obs, envs)``), else :func:`batched` of it."""
    if isinstance(agent, ModelBatch | PerEnvAgents | ResidualBatch):
        return agent
    return batched(agent)


def run_episode(
    agent: Any,
    env: gym.Env[Any, Any],
    seed: int,
    *,
    trace: bool = True,
    on_frame: FrameHook | None = None,
) -> Rollout:
    """One episode of ``agent`` (an agent, which drives itself, or a batch agent) on ``env`` reset with ``seed``,
    through the same engine (a batch of one): a video's episode, the reference's check, a test.

    Args:
        trace: keep the positions and the drive signal (plots).
        on_frame: see :data:`FrameHook`.
    """
    if isinstance(agent, ModelBatch | PerEnvAgents | ResidualBatch):
        return run_batch(agent, [env], [seed], trace=[trace], on_frame=[on_frame])[0]
    return envs_run_episode(agent, env, seed, trace=trace, on_frame=on_frame)
