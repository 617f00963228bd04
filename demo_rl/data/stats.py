"""Summary statistics of demo files: episodes, steps, success rate, episode times, who drove which maps."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from demo_rl.data.assist import InterventionCounts, count_interventions
from demo_rl.data.perturb import PerturbCounts, count_perturbed
from demo_rl.data.reader import DemoFile


@dataclass(frozen=True)
class DemoStats:
    """What ``demo-rl demos info`` reports.

    Attributes:
        episodes: number of episodes.
        steps: total number of steps.
        success_rate: fraction of successful episodes (``None`` without episodes).
        time_mean_s: mean simulated episode time (s), ``None`` without episodes.
        time_min_s: shortest simulated episode time (s).
        time_max_s: longest simulated episode time (s).
        participants: episodes per participant (``""`` = not given), most frequent first.
        drivers: episodes per driver, most frequent first.
        maps: episodes per map label (see :func:`~demo_rl.data.episode.map_label`), most frequent first.
        with_key_states: episodes that carry raw key states.
        skipped_incomplete: ignored episode groups of interrupted writes.
        interventions: who drove in assisted episodes (``None`` for a file without assistance).
        perturbed: the perturbed steps of perturbed episodes (``None`` for a file without perturbation).
    """

    episodes: int
    steps: int
    success_rate: float | None
    time_mean_s: float | None
    time_min_s: float | None
    time_max_s: float | None
    participants: dict[str, int]
    drivers: dict[str, int]
    maps: dict[str, int]
    with_key_states: int
    skipped_incomplete: int
    interventions: InterventionCounts | None = None
    perturbed: PerturbCounts | None = None


def summarize(demos: DemoFile) -> DemoStats:
    """Compute the :class:`DemoStats` of a loaded demo file."""
    eps = demos.episodes
    times = np.array([ep.time_s for ep in eps], dtype=np.float64)
    has = len(eps) > 0
    return DemoStats(
        episodes=len(eps),
        steps=demos.num_steps,
        success_rate=float(np.mean([ep.success for ep in eps])) if has else None,
        time_mean_s=float(times.mean()) if has else None,
        time_min_s=float(times.min()) if has else None,
        time_max_s=float(times.max()) if has else None,
        participants=dict(Counter(ep.participant for ep in eps).most_common()),
        drivers=dict(Counter(ep.driver for ep in eps).most_common()),
        maps=dict(Counter(ep.map_name for ep in eps).most_common()),
        with_key_states=sum(ep.key_states is not None for ep in eps),
        skipped_incomplete=demos.skipped_incomplete,
        interventions=count_interventions(eps) if demos.metadata.assisted else None,
        perturbed=_perturb_counts(demos),
    )


def _perturb_counts(demos: DemoFile) -> PerturbCounts | None:
    """The perturbed steps of a file (or files) with perturbed episodes, or None."""
    settings = demos.metadata.perturbation
    if settings is None and not any(ep.perturbed is not None for ep in demos.episodes):
        return None
    level = float(settings.get("level", 0.0)) if settings is not None else float("nan")
    return count_perturbed(demos.episodes, level)


def format_stats(demos: DemoFile, stats: DemoStats) -> str:
    """Render the metadata and statistics of a demo file as the text ``demo-rl demos info`` prints."""
    meta = demos.metadata

    def counts(d: dict[str, int]) -> str:
        return ", ".join(f"{k or '(none)'} ({n})" for k, n in d.items()) or "-"

    keys = ", ".join(meta.key_names) if meta.key_names else "(none recorded)"
    lines = [
        f"file: {', '.join(str(p) for p in demos.paths)}",
        f"env: {meta.env_id}  (schema {meta.schema_version}, demo-rl {meta.demo_rl_version}, "
        f"created {meta.created_utc})",
        f"control rate: {meta.control_rate_hz:g} Hz   observations: {meta.observation_space.shape} "
        f"{meta.observation_space.dtype}   actions: {meta.action_space.shape} {meta.action_space.dtype}",
        f"keys: {keys}   (key states in {stats.with_key_states} of {stats.episodes} episodes)",
        f"episodes: {stats.episodes}   steps: {stats.steps}   "
        + (f"success: {100 * stats.success_rate:.1f}%" if stats.success_rate is not None else "success: -"),
    ]
    if stats.time_mean_s is not None:
        lines.append(
            f"time per episode: mean {stats.time_mean_s:.2f} s, min {stats.time_min_s:.2f} s, "
            f"max {stats.time_max_s:.2f} s"
        )
    lines += [
        f"participants: {counts(stats.participants)}",
        f"drivers: {counts(stats.drivers)}",
        f"maps: {counts(stats.maps)}",
    ]
    if stats.interventions is not None:
        lines.append(stats.interventions.describe())
    if stats.perturbed is not None:
        lines.append(stats.perturbed.describe())
    if stats.skipped_incomplete:
        lines.append(f"skipped: {stats.skipped_incomplete} unfinished episode(s) of an interrupted write")
    return "\n".join(lines)


__all__ = ["DemoStats", "format_stats", "summarize"]
