"""Curricula of maze difficulty, in the vocabulary of ML-Agents.

A curriculum is an ordered list of lessons. Each lesson sets the random-map generator (difficulty, obstacle
density, start-heading randomisation, unexpected obstacles) and says when it is complete: a ``measure``
(``success_rate`` or ``reward``, the episode return), a ``threshold`` on its smoothed value, a minimum lesson
length in episodes, and the ``smoothing`` of the exponential moving average. Optionally a fraction of episodes
rehearses earlier lessons, and a lesson is demoted when its smoothed measure collapses below
``demotion_threshold``.

:class:`CurriculumState` is plain data, saved in checkpoints so that ``--resume`` continues the same lesson.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from demo_rl.config import from_dict, load_yaml, to_dict
from demo_rl.errors import ConfigError
from demo_rl.maps.generator import GeneratorConfig

Measure = Literal["success_rate", "reward"]


@dataclass(frozen=True)
class Completion:
    """When a lesson is complete."""

    measure: Measure = "success_rate"
    """What is measured per episode: success (1/0) or the episode return."""
    threshold: float = 0.8
    """Promote once the smoothed measure reaches this."""
    min_lesson_length: int = 100
    """Episodes to play in the lesson before promotion is considered."""
    smoothing: float = 0.98
    """Weight of the past in the exponential moving average of the measure (ML-Agents' ``signal_smoothing``)."""

    def __post_init__(self) -> None:
        if not (0.0 <= self.smoothing < 1.0):
            raise ConfigError(f"completion.smoothing must be in [0, 1), got {self.smoothing}")
        if self.min_lesson_length < 1:
            raise ConfigError(f"completion.min_lesson_length must be ≥ 1, got {self.min_lesson_length}")
        if self.measure == "success_rate" and not (0.0 < self.threshold <= 1.0):
            raise ConfigError(f"completion.threshold must be in (0, 1] for success_rate, got {self.threshold}")


@dataclass(frozen=True)
class Lesson:
    """One lesson: the map-generator settings and the completion criterion."""

    REMOVED_KEYS: ClassVar[dict[str, tuple[Any, str]]] = {
        "heading_randomisation": (
            None,
            "a lesson's heading_randomisation was removed: no curriculum set it (docs/experiments.md); the "
            "start-heading randomisation follows the lesson's difficulty",
        )
    }
    """Keys that are gone (:func:`demo_rl.config.from_dict` refuses them unless they hold their old default)."""

    name: str
    """A short name shown in logs and progress bars."""
    difficulty: float
    """Generator difficulty in [0, 1]."""
    obstacle_density: float | None = None
    """Override of the obstacle density (fraction of the arena), else derived from the difficulty."""
    serpentine_fraction: float = 0.0
    """Share of the lesson's maps that are serpentines (hairpin corridors; ``GeneratorConfig.serpentine_fraction``)."""
    unexpected_obstacles: int = 0
    """Obstacles added after planning, seen only by the lidar."""
    completion: Completion = field(default_factory=Completion)
    """When to move on (the last lesson never completes)."""

    def __post_init__(self) -> None:
        if not (0.0 <= self.difficulty <= 1.0):
            raise ConfigError(f"lesson {self.name!r}: difficulty must be in [0, 1], got {self.difficulty}")
        if not (0.0 <= self.serpentine_fraction <= 1.0):
            raise ConfigError(
                f"lesson {self.name!r}: serpentine_fraction must be in [0, 1], got {self.serpentine_fraction}"
            )
        if self.unexpected_obstacles < 0:
            raise ConfigError(f"lesson {self.name!r}: unexpected_obstacles must be ≥ 0")

    def task(self, base: GeneratorConfig | None = None) -> dict[str, Any]:
        """Keyword arguments for ``MazeEnv.set_task``."""
        gen = dataclasses.replace(
            base or GeneratorConfig(),
            obstacle_density=self.obstacle_density,
            heading_randomisation=None,  # derived from the difficulty, as every lesson has had
            serpentine_fraction=self.serpentine_fraction,
        )
        return {"difficulty": self.difficulty, "unexpected_obstacles": self.unexpected_obstacles, "generator": gen}


@dataclass(frozen=True)
class Curriculum:
    """An ordered list of lessons plus rehearsal and demotion settings."""

    lessons: tuple[Lesson, ...]
    """The lessons, easiest first."""
    rehearsal: float = 0.0
    """Fraction of episodes played on a uniformly chosen earlier lesson."""
    demotion_threshold: float | None = None
    """Go back one lesson when the smoothed measure of the current one falls below this (after the minimum
    lesson length); ``None`` disables demotion."""

    def __post_init__(self) -> None:
        if not self.lessons:
            raise ConfigError("a curriculum needs at least one lesson")
        if not (0.0 <= self.rehearsal < 1.0):
            raise ConfigError(f"rehearsal must be in [0, 1), got {self.rehearsal}")
        names = [lesson.name for lesson in self.lessons]
        if len(set(names)) != len(names):
            raise ConfigError("lesson names must be unique")

    @staticmethod
    def from_yaml(path: str | Path) -> Curriculum:
        """Load a curriculum YAML file (unknown keys are an error)."""
        return from_dict(Curriculum, load_yaml(path), where=str(path))

    @staticmethod
    def single(difficulty: float) -> Curriculum:
        """A one-lesson "curriculum": a fixed difficulty (for ``--no-curriculum`` ablations)."""
        return Curriculum(lessons=(Lesson(name=f"fixed-{difficulty:g}", difficulty=difficulty),))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for the resolved config)."""
        return dict(to_dict(self))


@dataclass
class CurriculumState:
    """Where a run is in its curriculum (mutable, checkpointed)."""

    lesson: int = 0
    episodes_in_lesson: int = 0
    smoothed: float | None = None
    total_episodes: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    """One entry per lesson change: ``{"step", "episode", "from", "to", "reason", "smoothed"}``."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> CurriculumState:
        return CurriculumState(**d)


class CurriculumTracker:
    """Feeds episode outcomes into a :class:`CurriculumState` and decides promotions and demotions."""

    def __init__(self, curriculum: Curriculum, state: CurriculumState | None = None) -> None:
        self.curriculum = curriculum
        self.state = state or CurriculumState()

    @property
    def lesson(self) -> Lesson:
        return self.curriculum.lessons[self.state.lesson]

    def record(self, *, success: bool, episode_return: float, lesson_index: int, step: int) -> str | None:
        """Add one finished episode; returns "promote"/"demote" when the lesson changed, else None.

        Episodes played on another lesson (rehearsal, or started before a change) are counted in the total but
        do not move the current lesson's measure.
        """
        st = self.state
        st.total_episodes += 1
        if lesson_index != st.lesson:
            return None
        comp = self.lesson.completion
        value = float(success) if comp.measure == "success_rate" else float(episode_return)
        st.smoothed = value if st.smoothed is None else comp.smoothing * st.smoothed + (1 - comp.smoothing) * value
        st.episodes_in_lesson += 1
        if st.episodes_in_lesson < comp.min_lesson_length:
            return None
        last = st.lesson == len(self.curriculum.lessons) - 1
        if not last and st.smoothed >= comp.threshold:
            return self._move(+1, "promote", step)
        thr = self.curriculum.demotion_threshold
        if thr is not None and st.lesson > 0 and st.smoothed < thr:
            return self._move(-1, "demote", step)
        return None

    def _move(self, delta: int, reason: str, step: int) -> str:
        st = self.state
        st.history.append(
            {
                "step": step,
                "episode": st.total_episodes,
                "from": self.curriculum.lessons[st.lesson].name,
                "to": self.curriculum.lessons[st.lesson + delta].name,
                "reason": reason,
                "smoothed": st.smoothed,
            }
        )
        st.lesson += delta
        st.episodes_in_lesson = 0
        st.smoothed = None
        return reason

    def sample_lesson(self, rng: np.random.Generator) -> int:
        """The lesson index for the next episode (the current one, or an earlier one when rehearsing)."""
        cur = self.state.lesson
        if cur > 0 and self.curriculum.rehearsal > 0 and rng.random() < self.curriculum.rehearsal:
            return int(rng.integers(0, cur))
        return cur
