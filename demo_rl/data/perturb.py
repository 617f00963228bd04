"""Demonstrations with recoveries (DART, Laskey et al. 2017; schema version 3): perturbed driving.

``demo-rl demos generate --perturb LEVEL`` and ``demo-rl record --perturb LEVEL`` push the applied action off
the demonstrator's now and then, so the vehicle drifts off the demonstrator's line and the episode shows how
the demonstrator steers back. The env steps with the *applied* (perturbed) action; the label stored as
``actions`` is the demonstrator's own action (the human model's choice from the state it sees, a person's
keys), so behaviour cloning trains on the corrections. Such a file's metadata holds ``perturbation`` (the
:class:`PerturbConfig` as JSON), and every episode holds, besides ``actions``:

* ``applied_actions`` ``(T, A)``: the action the env stepped with;
* ``perturbed`` ``(T,)`` uint8: 1 exactly where ``applied_actions`` differs from ``actions``.

The process (:class:`Perturber`). Every step outside a perturbation, one starts with probability
``1 - exp(-level * rate_hz * dt)``. It draws, per action axis, a random sign and a size
``level * U(min_size, max_size)`` (a fraction of the axis' half range), and a duration ``U(min_duration_s,
max_duration_s)``; for that many steps the applied action is ``clip(label + offset)`` to the action space. A
step where the clip leaves the label unchanged (the label already at the bound the offset pushes to) is not
flagged. The draws come from an explicit generator seeded with the episode seed (:func:`perturb_rng`) and do
not depend on the labels, so the same seed gives the same perturbation schedule and the same file. Level 0 is
no perturbation: the generators then write a plain file, equal to one written without ``--perturb``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from demo_rl.config import from_dict, to_dict
from demo_rl.data.assist import flag_runs
from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.text import plural

if TYPE_CHECKING:
    from demo_rl.data.episode import Episode
    from demo_rl.data.schema import DemoMetadata

TOLERANCE = 1e-6
"""How far (absolute) an applied action may lie outside the action space (as for the labels)."""

PERTURB_STREAM = 0x0DA27
"""Mixed into the episode seed, so the perturbation draws are independent of every other use of that seed."""


@dataclass(frozen=True)
class PerturbConfig:
    """The perturbation process of ``--perturb LEVEL`` (see the module docstring); only ``level`` is a CLI knob."""

    level: float = 0.0
    """Strength in [0, 1]: scales both the rate and the size of the perturbations; 0 perturbs nothing."""
    rate_hz: float = 0.5
    """Perturbations started per second of driving outside one, at level 1."""
    min_size: float = 0.5
    """Smallest offset per action axis at level 1, as a fraction of the axis' half range."""
    max_size: float = 1.0
    """Largest offset per action axis at level 1, as a fraction of the axis' half range."""
    min_duration_s: float = 0.2
    """Shortest time a perturbation is held (s)."""
    max_duration_s: float = 0.6
    """Longest time a perturbation is held (s)."""

    def __post_init__(self) -> None:
        """Check the ranges."""
        values = (self.level, self.rate_hz, self.min_size, self.max_size, self.min_duration_s, self.max_duration_s)
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"perturbation settings must be finite, got {values}")
        if not 0.0 <= self.level <= 1.0:
            raise ConfigError(f"perturb level must be in [0, 1], got {self.level:g}")
        if self.rate_hz < 0 or not 0 <= self.min_size <= self.max_size:
            raise ConfigError("perturbation: rate_hz must be >= 0 and 0 <= min_size <= max_size")
        if not 0 < self.min_duration_s <= self.max_duration_s:
            raise ConfigError("perturbation: need 0 < min_duration_s <= max_duration_s")

    @property
    def active(self) -> bool:
        """Whether this process perturbs at all (``level > 0``)."""
        return self.level > 0 and self.rate_hz > 0

    def to_json_dict(self) -> dict[str, Any]:
        """The settings as stored in a file's ``perturbation`` attribute."""
        out: dict[str, Any] = to_dict(self)
        return out

    @classmethod
    def from_json_dict(cls, data: Mapping[str, Any], *, where: str) -> PerturbConfig:
        """The settings of a file's ``perturbation`` attribute.

        Raises:
            DemoFileError: unknown keys or values out of range.
        """
        try:
            return from_dict(cls, data, where=where)
        except ConfigError as exc:
            raise DemoFileError(str(exc)) from None


def perturb_rng(seed: int | None, episode: int = 0) -> np.random.Generator:
    """The generator of one episode's perturbations: from its reset seed (or, without one, its index)."""
    key = [PERTURB_STREAM, 0 if seed is None else 1, int(episode if seed is None else seed)]
    return np.random.default_rng(np.random.SeedSequence(key))


class Perturber:
    """The perturbation process of one episode: ``apply(label)`` returns the applied action and its flag."""

    def __init__(
        self, config: PerturbConfig, low: np.ndarray, high: np.ndarray, dt: float, rng: np.random.Generator
    ) -> None:
        """Args: the settings, the action space bounds, the control period (s) and the episode's generator."""
        self.config = config
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        self.dt = float(dt)
        self.rng = rng
        self.offset = np.zeros_like(self.low)
        self.remaining = 0
        """Steps left of the perturbation in progress (0: none)."""
        self.start_prob = 1.0 - math.exp(-config.level * config.rate_hz * self.dt)

    def _maybe_start(self) -> None:
        cfg = self.config
        if self.rng.random() >= self.start_prob:
            return
        half = (self.high - self.low) / 2.0
        sign = self.rng.choice((-1.0, 1.0), size=self.low.shape)
        size = cfg.level * self.rng.uniform(cfg.min_size, cfg.max_size, size=self.low.shape)
        self.offset = sign * size * half
        duration = self.rng.uniform(cfg.min_duration_s, cfg.max_duration_s)
        self.remaining = max(1, round(duration / self.dt))

    def apply(self, label: Any) -> tuple[np.ndarray, bool]:
        """The action to step the env with for the demonstrator's ``label``, and whether it differs from it."""
        act = np.asarray(label)
        if self.remaining == 0:
            self._maybe_start()
        if self.remaining == 0:
            return act.copy(), False
        self.remaining -= 1
        applied = np.clip(act.astype(np.float64) + self.offset, self.low, self.high).astype(act.dtype)
        return applied, bool(np.any(applied != act))


def perturb_step(meta: DemoMetadata, action: np.ndarray, applied_action: Any, t: int) -> np.ndarray | None:
    """Check one step's applied action against the metadata; return it (``None`` for an unperturbed file).

    Raises:
        DemoFileError: an applied action missing in a perturbed file or given in another, of the wrong shape,
            not finite or outside the action space.
    """
    if meta.perturbation is None:
        if applied_action is not None:
            raise DemoFileError(f"step {t}: applied action given, but the file is not perturbed")
        return None
    if applied_action is None:
        raise DemoFileError(f"step {t}: a perturbed file needs the applied action on every step")
    space = meta.action_space
    act = np.array(applied_action, dtype=space.dtype, copy=True)
    if act.shape != action.shape:
        raise DemoFileError(f"step {t}: applied action has shape {act.shape}, expected {action.shape}")
    if not np.all(np.isfinite(act)):
        raise DemoFileError(f"step {t}: applied action {act.tolist()} contains NaN or inf")
    if np.any(act < space.low - TOLERANCE) or np.any(act > space.high + TOLERANCE):
        raise DemoFileError(f"step {t}: applied action {act.tolist()} is outside the action space")
    return act


def perturbed_flags(actions: np.ndarray, applied: np.ndarray) -> np.ndarray:
    """``(T,)`` uint8: 1 where the applied action differs from the label."""
    diff = np.asarray(applied) != np.asarray(actions)
    return diff.reshape(len(diff), -1).any(axis=1).astype(np.uint8)


def perturb_problem(ep: Episode, meta: DemoMetadata) -> str | None:
    """A one-line description of the first problem of an episode's perturbation datasets, or ``None``."""
    have = (ep.applied_actions is not None, ep.perturbed is not None)
    if meta.perturbation is None:
        return "has applied_actions or perturbed, but the file is not perturbed" if any(have) else None
    if not all(have):
        return "a perturbed episode needs both 'applied_actions' and 'perturbed'"
    assert ep.applied_actions is not None and ep.perturbed is not None
    applied, flags = np.asarray(ep.applied_actions), np.asarray(ep.perturbed)
    if applied.shape != ep.actions.shape:
        return f"applied_actions have shape {applied.shape}, expected {ep.actions.shape}"
    if flags.shape != (len(ep.actions),):
        return f"perturbed has shape {flags.shape}, expected ({len(ep.actions)},)"
    if not np.isin(flags, (0, 1)).all():
        return "perturbed must be 0 or 1"
    if not np.isfinite(applied).all():
        return "applied_actions contain NaN or inf"
    space = meta.action_space
    if np.any(applied < space.low - TOLERANCE) or np.any(applied > space.high + TOLERANCE):
        return "applied_actions lie outside the action space"
    wrong = np.flatnonzero(perturbed_flags(ep.actions, applied) != flags)
    if wrong.size:
        return f"perturbed disagrees with applied_actions != actions at step {int(wrong[0])}"
    return None


@dataclass(frozen=True)
class PerturbCounts:
    """How much perturbed episodes were pushed off their demonstrator's actions."""

    level: float
    """The files' perturb level."""
    episodes: int
    """Perturbed episodes (episodes with the perturbation datasets)."""
    steps: int
    """Their steps."""
    perturbed_steps: int
    """Steps whose applied action differed from the label."""
    perturbations: int
    """Runs of perturbed steps."""

    def describe(self) -> str:
        """One line for ``demos info``."""
        share = f" ({100 * self.perturbed_steps / self.steps:.1f} %)" if self.steps else ""
        return (
            f"perturbed (level {self.level:g}): {self.perturbed_steps} of {self.steps} steps{share} applied a "
            f"perturbed action, {plural(self.perturbations, 'perturbation')}, in {plural(self.episodes, 'episode')}"
        )


def count_perturbed(episodes: Any, level: float) -> PerturbCounts:
    """Count the perturbed steps of the episodes that carry perturbation datasets (others are ignored)."""
    eps = [ep for ep in episodes if ep.perturbed is not None]
    return PerturbCounts(
        level=level,
        episodes=len(eps),
        steps=sum(ep.num_steps for ep in eps),
        perturbed_steps=sum(int(np.sum(ep.perturbed)) for ep in eps),
        perturbations=sum(flag_runs(ep.perturbed) for ep in eps),
    )


__all__ = [
    "PerturbConfig",
    "PerturbCounts",
    "Perturber",
    "count_perturbed",
    "perturb_problem",
    "perturb_rng",
    "perturb_step",
    "perturbed_flags",
]
