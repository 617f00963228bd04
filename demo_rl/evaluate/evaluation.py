"""Evaluate agents on named maps and on held-out random maps: records, plots and videos.

Seeds. Evaluation never touches training seeds: random evaluation map ``i`` is generated from
``seed + EVAL_SEED_OFFSET + i`` and episodes reset the env with seeds from the same range
(:func:`episode_seed`); training draws its maps from the env's own ``np_random`` with small seeds. The same agent,
map and seed always give the same record (the env, the heuristic drivers and ``predict(deterministic=True)`` are
deterministic).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from demo_rl.envs.registration import ENV_IDS
from demo_rl.errors import ConfigError, MapError, PlanningError
from demo_rl.evaluate.agents import Agent, agent_label, load_agent
from demo_rl.evaluate.records import EpisodeRecord, ratio
from demo_rl.evaluate.rollout import VIDEO_EVERY, Rollout, run_episode
from demo_rl.maps.builtin import resolve_map
from demo_rl.maps.generator import GeneratorConfig, generate_map
from demo_rl.maps.model import MazeMap
from demo_rl.planning.lower_bound import lower_bound_s
from demo_rl.text import plural
from demo_rl.vehicles import VEHICLES

if TYPE_CHECKING:
    from demo_rl.reference.model import Reference

EVAL_SEED_OFFSET = 10_000_000
"""Evaluation seeds start here (random maps ``seed + offset + i``), far from any training seed."""


@dataclass(frozen=True)
class EvaluationConfig:
    """What to evaluate."""

    vehicle: str = "car"
    """"car" or "drone"."""
    agents: tuple[str, ...] = ("heuristic",)
    """Agent specs ("heuristic", "heuristic-quantised", "human-model", "reference" or model ``.zip`` paths), side by
    side."""
    maps: tuple[str, ...] = ()
    """Named maps: built-in letters or map JSON files."""
    random_maps: int = 0
    """How many random maps to add."""
    difficulty: float = 0.5
    """Difficulty of the random maps, in [0, 1]."""
    serpentine_fraction: float = 0.0
    """Share of the random maps that are serpentines (``GeneratorConfig.serpentine_fraction``; 0: none)."""
    episodes: int = 1
    """Episodes per map and agent."""
    seed: int = 0
    """Base seed (see :func:`episode_seed`)."""
    unexpected_obstacles: int = 0
    """Obstacles dropped on the planned path at every reset (placed by the episode seed)."""
    plot_dir: Path | None = None
    """Write one path plot per (map, agent), of its first episode, here."""
    video_dir: Path | None = None
    """Write one video per episode here."""
    references: bool = True
    """Look up (or build and cache) each map's reference trajectory (:mod:`demo_rl.reference`) for ``reference_s``
    and the ×REF column; plots draw its tracked run under the agent's."""

    def __post_init__(self) -> None:
        if self.vehicle not in VEHICLES:
            raise ConfigError(f"unknown vehicle {self.vehicle!r} (expected 'car' or 'drone')")
        if not self.agents:
            raise ConfigError("no agent to evaluate")
        if self.episodes < 1:
            raise ConfigError(f"episodes must be at least 1, got {self.episodes}")
        if self.random_maps < 0:
            raise ConfigError(f"the number of random maps must be ≥ 0, got {self.random_maps}")
        if not (0.0 <= self.difficulty <= 1.0):
            raise ConfigError(f"difficulty must be in [0, 1], got {self.difficulty}")
        if not (0.0 <= self.serpentine_fraction <= 1.0):
            raise ConfigError(f"the serpentine fraction must be in [0, 1], got {self.serpentine_fraction}")
        if self.unexpected_obstacles < 0:
            raise ConfigError(f"unexpected obstacles must be ≥ 0, got {self.unexpected_obstacles}")
        if self.seed < 0:
            raise ConfigError(f"seed must be ≥ 0, got {self.seed}")
        if not self.maps and self.random_maps == 0:
            raise ConfigError("no maps to evaluate on (give maps or a number of random maps)")


@dataclass(frozen=True)
class MapTask:
    """One map to evaluate on, with what the records need."""

    maze_map: MazeMap
    lower_bound_s: float
    map_seed: int | None = None
    difficulty: float | None = None
    reference: Reference | None = None


@dataclass
class EvaluationResult:
    """Records (in evaluation order) and the files written."""

    records: list[EpisodeRecord] = field(default_factory=list)
    agents: list[str] = field(default_factory=list)
    plots: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)


def random_map_seed(seed: int, i: int) -> int:
    """The seed of random evaluation map ``i``."""
    return seed + EVAL_SEED_OFFSET + i


def episode_seed(config: EvaluationConfig, task: MapTask, episode: int) -> int:
    """The ``env.reset`` seed of an episode: from the map's seed for random maps, else from the base seed."""
    base = task.map_seed if task.map_seed is not None else config.seed + EVAL_SEED_OFFSET
    return base + episode


def map_tasks(config: EvaluationConfig) -> list[MapTask]:
    """The named maps (raising :class:`~demo_rl.errors.MapError` for a bad one), then the random maps."""
    tasks = []
    for spec in config.maps:
        m = resolve_map(spec)
        try:
            tasks.append(MapTask(m, _bound(m, config.vehicle)))
        except PlanningError as exc:  # the map's file, not only the planner's coordinates
            raise MapError(f"{spec}: the goal is unreachable for the {config.vehicle}: {exc}") from None
    for i in range(config.random_maps):
        s = random_map_seed(config.seed, i)
        gen = GeneratorConfig(serpentine_fraction=config.serpentine_fraction) if config.serpentine_fraction else None
        m = generate_map(s, config.difficulty, config.vehicle, gen)
        tasks.append(MapTask(m, _bound(m, config.vehicle), map_seed=s, difficulty=config.difficulty))
    return tasks


def with_references(tasks: list[MapTask], vehicle: str) -> list[MapTask]:
    """``tasks`` with each map's reference (from the cache, or built and cached)."""
    import dataclasses

    from demo_rl.reference.build import reference_for

    return [dataclasses.replace(t, reference=reference_for(t.maze_map, vehicle)) for t in tasks]


def _bound(m: MazeMap, vehicle: str) -> float:
    from demo_rl.envs.config import CONTROL_DT

    return max(lower_bound_s(m, vehicle), CONTROL_DT)  # reaching the goal takes at least one step


def unique_labels(specs: tuple[str, ...]) -> list[str]:
    """Agent labels, with ``#2``, ``#3`` … appended to repeats."""
    labels: list[str] = []
    for spec in specs:
        base = agent_label(spec)
        label, k = base, 1
        while label in labels:
            k += 1
            label = f"{base}#{k}"
        labels.append(label)
    return labels


def make_env(vehicle: str, maze_map: MazeMap, unexpected_obstacles: int, render: bool) -> gym.Env[Any, Any]:
    """The env of ``vehicle`` on ``maze_map``."""
    return gym.make(
        ENV_IDS[vehicle],
        map=maze_map,
        unexpected_obstacles=unexpected_obstacles,
        render_mode="rgb_array" if render else None,
    )


def evaluate(
    config: EvaluationConfig,
    *,
    progress: Callable[[EpisodeRecord], None] | None = None,
    notice: Callable[[str], None] | None = None,
) -> EvaluationResult:
    """Run every agent for ``config.episodes`` episodes on every map; write plots and videos if asked.

    Bad input fails before any episode runs: an unknown map (MapError), an unknown agent (ConfigError), a model
    that cannot be loaded or does not fit the env (ModelError). ``notice`` gets one line per map whose reference
    is not the optimiser's (a failed solve, or the car's profile line).
    """
    if config.video_dir is not None:
        from demo_rl.evaluate.video import require_ffmpeg

        require_ffmpeg()
    tasks = map_tasks(config)
    labels = unique_labels(config.agents)
    probe = make_env(config.vehicle, tasks[0].maze_map, 0, False)
    agents: list[Agent] = [load_agent(spec, config.vehicle, probe) for spec in config.agents]
    probe.close()
    if config.references:
        tasks = with_references(tasks, config.vehicle)
        for t in tasks:
            if notice is not None and t.reference is not None and t.reference.method != "ocp":
                notice(f"reference {t.maze_map.name} ({config.vehicle}): {t.reference.status}")
    result = EvaluationResult(agents=labels)
    for task in tasks:
        env = make_env(config.vehicle, task.maze_map, config.unexpected_obstacles, False)
        time_limit = float(env.unwrapped.config.time_limit_s)  # type: ignore[attr-defined]
        fps = env.metadata.get("render_fps", 20) / VIDEO_EVERY
        for label, agent in zip(labels, agents, strict=True):
            for j in range(config.episodes):
                seed = episode_seed(config, task, j)
                stem = f"{_safe(task.maze_map.name)}_{_safe(label)}"
                if config.video_dir is None:
                    roll = run_episode(agent, env, seed)
                else:
                    from demo_rl.evaluate.video import VideoWriter, render_video_frame

                    with VideoWriter(config.video_dir / f"{stem}_ep{j}", fps) as video:  # frames streamed
                        roll = run_episode(agent, env, seed, on_frame=lambda e: video.append(render_video_frame(e)))
                    result.videos.append(video.path)
                record = _record(config, task, label, seed, j, roll, time_limit)
                result.records.append(record)
                if progress is not None:
                    progress(record)
                if config.plot_dir is not None and j == 0:
                    result.plots.append(_plot(config.plot_dir / f"{stem}.png", env, roll, record, task.reference))
        env.close()
    return result


def _record(
    config: EvaluationConfig, task: MapTask, label: str, seed: int, episode: int, roll: Rollout, time_limit: float
) -> EpisodeRecord:
    info = roll.info
    success = bool(info["success"])
    time_s = round(float(info["time_s"]), 6) if success else time_limit
    ref = task.reference.reference_s if task.reference is not None else None
    return EpisodeRecord(
        map=task.maze_map.name,
        vehicle=config.vehicle,
        agent=label,
        seed=seed,
        episode=episode,
        success=success,
        time_s=time_s,
        collisions=int(info["collisions"]),
        checkpoints_passed=int(info["checkpoints_passed"]),
        checkpoints_total=int(info["checkpoints_total"]),
        path_length_m=round(float(info["path_length_m"]), 6),
        lower_bound_s=round(task.lower_bound_s, 6),
        ratio_to_lower_bound=round(ratio(time_s, task.lower_bound_s), 6) if success else None,
        steps=roll.steps,
        map_seed=task.map_seed,
        difficulty=task.difficulty,
        unexpected_obstacles=config.unexpected_obstacles,
        reference_s=ref,
        ratio_to_reference=round(ratio(time_s, ref), 6) if success and ref is not None else None,
    )


def _plot(
    path: Path, env: gym.Env[Any, Any], roll: Rollout, record: EpisodeRecord, reference: Reference | None = None
) -> Path:
    from demo_rl.evaluate.plots import plot_path

    u: Any = env.unwrapped
    outcome = f"{record.time_s:.2f} s" if record.success else "did not finish"
    ref = "" if record.reference_s is None else f", reference {record.reference_s:.2f} s"
    title = (
        f"map {record.map} · {record.vehicle} · {record.agent}: {outcome}, {plural(record.collisions, 'crash')} "
        f"(lower bound {record.lower_bound_s:.2f} s{ref})"
    )
    return plot_path(
        path,
        u.maze_map,
        roll.positions,
        roll.drive,
        checkpoints=u.checkpoints,
        checkpoint_radius=u.config.checkpoint_radius,
        unexpected=getattr(u, "unexpected", ()),
        title=title,
        reference=reference.tracked if reference is not None else None,
    )


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-") or "map"
