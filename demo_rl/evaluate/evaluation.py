"""Evaluate agents on named maps and on held-out random maps: records, plots and videos.

Seeds. Evaluation never touches training seeds: random evaluation map ``i`` is generated from
``seed + EVAL_SEED_OFFSET + i`` and episodes reset the env with seeds from the same range (the
:class:`~demo_rl.agents.spec.EvaluationSpec` of :func:`evaluation_spec`, ``random_draw="map-seed"``); training
draws its maps from the env's own ``np_random`` with small seeds. The same agent,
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

from demo_rl.agents import Agent, agent_label, load_agent
from demo_rl.agents.evaluator import Episode, EpisodeTask, episode_tasks, make_env, run_episode, run_spec
from demo_rl.agents.spec import EvaluationSpec
from demo_rl.envs.rollout import VIDEO_EVERY, Rollout
from demo_rl.errors import ConfigError, MapError, PlanningError
from demo_rl.evaluate.records import EpisodeRecord, ratio
from demo_rl.maps.model import MazeMap
from demo_rl.planning.lower_bound import lower_bound_s
from demo_rl.text import plural
from demo_rl.vehicles import DEFAULT_VEHICLE, check_vehicle

if TYPE_CHECKING:
    from demo_rl.reference.model import Reference

EVAL_SEED_OFFSET = 10_000_000
"""Evaluation seeds start here (random maps ``seed + offset + i``), far from any training seed."""


@dataclass(frozen=True)
class EvaluationConfig:
    """What to evaluate."""

    vehicle: str = DEFAULT_VEHICLE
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

    stall_s: float = 0.0
    """Stall rule (:attr:`~demo_rl.agents.spec.EvaluationSpec.stall_s`): off (0) unless asked for."""

    def __post_init__(self) -> None:
        check_vehicle(self.vehicle)
        if not self.agents:
            raise ConfigError("no agent to evaluate")
        if self.seed < 0:  # checked here: the spec sees it moved up by EVAL_SEED_OFFSET
            raise ConfigError(f"seed must be ≥ 0, got {self.seed}")
        evaluation_spec(self)  # the episodes, random maps, difficulty, generator and stall settings, checked once
        if not self.maps and self.random_maps == 0:
            raise ConfigError("no maps to evaluate on (give maps or a number of random maps)")


@dataclass
class EvaluationResult:
    """Records (in evaluation order) and the files written."""

    records: list[EpisodeRecord] = field(default_factory=list)
    agents: list[str] = field(default_factory=list)
    plots: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)


def evaluation_spec(config: EvaluationConfig) -> EvaluationSpec:
    """The :class:`~demo_rl.agents.spec.EvaluationSpec` of ``config``: its seeds moved up by
    :data:`EVAL_SEED_OFFSET`, random map ``i`` generated from ``seed + offset + i``."""
    return EvaluationSpec(
        maps=config.maps,
        random_maps=config.random_maps,
        difficulty=config.difficulty,
        seed=config.seed + EVAL_SEED_OFFSET,
        random_draw="map-seed",
        episodes=config.episodes,
        stall_s=config.stall_s,
        serpentine_fraction=config.serpentine_fraction,
        unexpected_obstacles=config.unexpected_obstacles,
    )


def random_map_seed(seed: int, i: int) -> int:
    """The seed of random evaluation map ``i``."""
    return seed + EVAL_SEED_OFFSET + i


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


class _Maps:
    """Per map of the spec: its lower bound and reference, computed once."""

    def __init__(self, vehicle: str, references: bool, notice: Callable[[str], None] | None) -> None:
        self.vehicle = vehicle
        self.references = references
        self.notice = notice
        self._bounds: dict[int, float] = {}
        self._refs: dict[int, Reference | None] = {}

    def bounds(self, tasks: list[EpisodeTask], names: tuple[str, ...]) -> None:
        """The lower bound of every map (``names``: the named maps' specs, for a MapError that names the file)."""
        for t in tasks:
            if t.map_index in self._bounds or t.maze_map is None:
                continue
            try:
                self._bounds[t.map_index] = _bound(t.maze_map, self.vehicle)
            except PlanningError as exc:  # the map's file, not only the planner's coordinates
                if t.map_index >= len(names):
                    raise
                where = names[t.map_index]
                raise MapError(f"{where}: the goal is unreachable for the {self.vehicle}: {exc}") from None

    def references_of(self, tasks: list[EpisodeTask]) -> None:
        """The reference of every map, before any episode (a failed solve is noticed)."""
        for t in tasks:
            if t.map_index not in self._refs and t.maze_map is not None:
                self._refs[t.map_index] = self._reference(t.maze_map)

    def _reference(self, m: MazeMap) -> Reference | None:
        if not self.references:
            return None
        from demo_rl.reference.build import reference_for

        ref = reference_for(m, self.vehicle)
        if self.notice is not None and ref.method != "ocp":
            self.notice(f"reference {m.name} ({self.vehicle}): {ref.status}")
        return ref

    def bound(self, task: EpisodeTask) -> float:
        return self._bounds[task.map_index]

    def reference(self, task: EpisodeTask) -> Reference | None:
        return self._refs.get(task.map_index)


def evaluate(
    config: EvaluationConfig,
    *,
    progress: Callable[[EpisodeRecord], None] | None = None,
    notice: Callable[[str], None] | None = None,
) -> EvaluationResult:
    """Run every agent for ``config.episodes`` episodes on every map; write plots and videos if asked.

    Each agent's episodes run together in the batched evaluator (:func:`demo_rl.agents.evaluator.run_spec`);
    records come out in the order map, agent, episode. Bad input fails before any episode runs: an unknown map
    (MapError), an unknown agent (ConfigError), a model that cannot be loaded or does not fit the env
    (ModelError). ``notice`` gets one line per map whose reference is not the optimiser's (a failed solve, or the
    car's profile line); ``progress`` one call per episode as it ends.
    """
    if config.video_dir is not None:
        from demo_rl.evaluate.video import require_ffmpeg

        require_ffmpeg()
    spec = evaluation_spec(config)
    tasks = episode_tasks(spec, config.vehicle)
    maps = _Maps(config.vehicle, config.references, notice)
    maps.bounds(tasks, config.maps)
    labels = unique_labels(config.agents)
    probe = make_env(spec, config.vehicle, tasks[0])
    agents: list[Agent] = [load_agent(a, config.vehicle, probe) for a in config.agents]
    probe.close()
    maps.references_of(tasks)
    by_agent: list[list[EpisodeRecord]] = []
    result = EvaluationResult(agents=labels)
    for label, agent in zip(labels, agents, strict=True):

        def done(ep: Episode, label: str = label) -> None:
            if progress is not None:
                progress(_record(config, ep, label, maps))

        if config.video_dir is None:
            episodes = run_spec(spec, config.vehicle, agent, trace=_first_episode(config), on_done=done, tasks=tasks)
        else:
            episodes = _with_videos(config, spec, agent, tasks, label, result, done)
        by_agent.append([_record(config, ep, label, maps) for ep in episodes])
        for ep, record in zip(episodes, by_agent[-1], strict=True):
            if config.plot_dir is not None and ep.task.episode == 0 and ep.env is not None:
                path = config.plot_dir / f"{_safe(record.map)}_{_safe(label)}.png"
                result.plots.append(_plot(path, ep.env, ep.rollout, record, maps.reference(ep.task)))
            ep.close()
    result.records = _in_order(tasks, by_agent, config.episodes)
    return result


def _first_episode(config: EvaluationConfig) -> Callable[[EpisodeTask], bool] | None:
    return None if config.plot_dir is None else (lambda t: t.episode == 0)


def _in_order(tasks: list[EpisodeTask], by_agent: list[list[EpisodeRecord]], episodes: int) -> list[EpisodeRecord]:
    """Records in the order map, agent, episode (each agent's list is in the spec's order)."""
    out: list[EpisodeRecord] = []
    for start in range(0, len(tasks), episodes):
        for records in by_agent:
            out += records[start : start + episodes]
    return out


def _with_videos(
    config: EvaluationConfig,
    spec: EvaluationSpec,
    agent: Agent,
    tasks: list[EpisodeTask],
    label: str,
    result: EvaluationResult,
    done: Callable[[Episode], None],
) -> list[Episode]:
    """The episodes one at a time through the same engine, each streaming its frames into its video file (the
    exact forward pass makes them the batched episodes)."""
    from demo_rl.evaluate.video import VideoWriter, render_video_frame

    assert config.video_dir is not None
    out = []
    for task in tasks:
        env = make_env(spec, config.vehicle, task, render=True)
        fps = env.metadata.get("render_fps", 20) / VIDEO_EVERY
        stem = f"{_safe(task.maze_map.name if task.maze_map is not None else 'map')}_{_safe(label)}"
        with VideoWriter(config.video_dir / f"{stem}_ep{task.episode}", fps) as video:  # frames streamed
            hook = lambda e: video.append(render_video_frame(e))  # noqa: E731
            roll = run_episode(agent, env, task.reset_seed, trace=config.plot_dir is not None, on_frame=hook)
        result.videos.append(video.path)
        ep = Episode(task, env, roll, env.unwrapped.maze_map, spec.time_limit_s)  # type: ignore[attr-defined]
        done(ep)
        out.append(ep)
    return out


def _record(config: EvaluationConfig, ep: Episode, label: str, maps: _Maps) -> EpisodeRecord:
    info = ep.rollout.info
    task = ep.task
    bound = maps.bound(task)
    time_limit = ep.time_limit_s
    success = bool(info["success"])
    time_s = round(float(info["time_s"]), 6) if success else time_limit
    reference = maps.reference(task)
    ref = reference.reference_s if reference is not None else None
    return EpisodeRecord(
        map=ep.maze_map.name,
        vehicle=config.vehicle,
        agent=label,
        seed=task.reset_seed,
        episode=task.episode,
        success=success,
        time_s=time_s,
        collisions=int(info["collisions"]),
        checkpoints_passed=int(info["checkpoints_passed"]),
        checkpoints_total=int(info["checkpoints_total"]),
        path_length_m=round(float(info["path_length_m"]), 6),
        lower_bound_s=round(bound, 6),
        ratio_to_lower_bound=round(ratio(time_s, bound), 6) if success else None,
        steps=ep.rollout.steps,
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
