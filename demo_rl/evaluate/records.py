"""Evaluation records: one per episode, a summary per (agent, map), and the JSON file that holds them."""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from demo_rl.errors import ConfigError
from demo_rl.runinfo import atomic_output, output_error


@dataclass(frozen=True)
class EpisodeRecord:
    """The outcome of one evaluation episode."""

    map: str
    """Map name (built-in letter, file stem or ``random-d…-s…``)."""
    vehicle: str
    """"car" or "drone"."""
    agent: str
    """Agent label ("heuristic", a model file's stem)."""
    seed: int
    """Seed of ``env.reset`` (places the unexpected obstacles)."""
    episode: int
    """Episode index on this map."""
    success: bool
    """Reached the goal within the time limit."""
    time_s: float
    """Simulated seconds to the goal; the time limit (150) when it did not finish."""
    collisions: int
    """Crashes (starts of contact with a wall or obstacle)."""
    checkpoints_passed: int
    """Checkpoints passed."""
    checkpoints_total: int
    """Checkpoints of the map."""
    path_length_m: float
    """Distance driven (m)."""
    lower_bound_s: float
    """The time no controller can beat (:mod:`demo_rl.planning.lower_bound`)."""
    ratio_to_lower_bound: float | None
    """``time_s / lower_bound_s``; ``None`` when it did not finish (a DNF has no ratio)."""
    steps: int
    """Env steps taken."""
    map_seed: int | None = None
    """Seed the random map was generated from (None for named maps)."""
    difficulty: float | None = None
    """Difficulty of the random map (None for named maps)."""
    unexpected_obstacles: int = 0
    """Obstacles added after planning."""
    reference_s: float | None = None
    """The map's reference time (:mod:`demo_rl.reference`): the near-time-optimal line tracked in the env; None
    when references were not asked for or the tracker did not finish."""
    ratio_to_reference: float | None = None
    """``time_s / reference_s``; ``None`` for a DNF or without a reference."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


@dataclass(frozen=True)
class Summary:
    """Aggregate of the episodes of one agent on one map, or on a group of random maps."""

    map: str
    """Map name, or ``random(d=…)`` for a group of random maps."""
    vehicle: str
    """"car" or "drone"."""
    agent: str
    """Agent label."""
    episodes: int
    """Episodes aggregated."""
    maps: int
    """Distinct maps aggregated (1 for a named map)."""
    success_rate: float
    """Fraction of episodes that reached the goal."""
    mean_time_s: float
    """Mean ``time_s`` (DNF counts as the time limit)."""
    best_time_s: float
    """Least ``time_s``."""
    mean_collisions: float
    """Mean crashes per episode."""
    lower_bound_s: float
    """Mean lower bound of the maps (s)."""
    ratio_to_lower_bound: float | None
    """Mean of ``time_s / lower_bound_s`` over the finished episodes only (a DNF has no ratio; counting it as
    150 s would make a ratio of the time limit); ``None`` when no episode finished."""
    finished: int = 0
    """Episodes that reached the goal (those the ratio is the mean of)."""
    reference_s: float | None = None
    """Mean reference time of the maps that have one (s)."""
    ratio_to_reference: float | None = None
    """Mean of ``time_s / reference_s`` over the finished episodes on maps with a reference; ``None`` if none."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


def summarise(records: Sequence[EpisodeRecord], label: str | None = None) -> Summary:
    """Aggregate ``records`` (one agent and vehicle); ``label`` names the group (default: the map name)."""
    if not records:
        raise ConfigError("no episodes to summarise")
    n = len(records)
    ratios = [r.ratio_to_lower_bound for r in records if r.success and r.ratio_to_lower_bound is not None]
    refs = [r.reference_s for r in records if r.reference_s is not None]
    ref_ratios = [r.ratio_to_reference for r in records if r.success and r.ratio_to_reference is not None]
    return Summary(
        map=label if label is not None else records[0].map,
        vehicle=records[0].vehicle,
        agent=records[0].agent,
        episodes=n,
        maps=len({r.map for r in records}),
        success_rate=sum(r.success for r in records) / n,
        mean_time_s=sum(r.time_s for r in records) / n,
        best_time_s=min(r.time_s for r in records),
        mean_collisions=sum(r.collisions for r in records) / n,
        lower_bound_s=sum(r.lower_bound_s for r in records) / n,
        ratio_to_lower_bound=sum(ratios) / len(ratios) if ratios else None,
        finished=sum(r.success for r in records),
        reference_s=sum(refs) / len(refs) if refs else None,
        ratio_to_reference=sum(ref_ratios) / len(ref_ratios) if ref_ratios else None,
    )


def summaries_by_map(records: Iterable[EpisodeRecord]) -> list[Summary]:
    """One :class:`Summary` per (agent, map), in first-seen order."""
    groups: dict[tuple[str, str], list[EpisodeRecord]] = {}
    for r in records:
        groups.setdefault((r.agent, r.map), []).append(r)
    return [summarise(g) for g in groups.values()]


def random_group_label(difficulty: float) -> str:
    """The name of the group of random maps of one difficulty."""
    return f"random(d={difficulty:g})"


def summaries_of_random(records: Iterable[EpisodeRecord]) -> list[Summary]:
    """One :class:`Summary` per (agent, difficulty) over the random-map episodes."""
    groups: dict[tuple[str, float], list[EpisodeRecord]] = {}
    for r in records:
        if r.map_seed is not None and r.difficulty is not None:
            groups.setdefault((r.agent, r.difficulty), []).append(r)
    return [summarise(g, random_group_label(d)) for (_, d), g in groups.items()]


def write_json(path: str | Path, records: Sequence[EpisodeRecord], meta: dict[str, Any]) -> Path:
    """Write ``{"meta", "episodes", "summary", "random"}`` to ``path`` (summaries per map and per random group)."""
    p = Path(path)
    doc = {
        "meta": meta,
        "episodes": [r.to_dict() for r in records],
        "summary": [s.to_dict() for s in summaries_by_map(records)],
        "random": [s.to_dict() for s in summaries_of_random(records)],
    }
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
    try:
        if p.parent and not p.parent.exists():
            p.parent.mkdir(parents=True)
        with atomic_output(p) as tmp:  # a full disk leaves the previous file, never half a JSON document
            tmp.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise output_error(p, exc, "the table above has the results") from None
    return p


def ratio(time_s: float, lower_bound: float) -> float:
    """``time_s / lower_bound`` (the bound floored at a microsecond)."""
    return time_s / max(lower_bound, 1e-6)
