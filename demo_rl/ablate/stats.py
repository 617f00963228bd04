"""Aggregate statistics for few-run RL comparisons (Agarwal et al., 2021, "Deep RL at the edge of the
statistical precipice"), implemented here and tested against hand-computed values. rliable 1.2.0 cannot be used
on this stack (its bootstrap needs arch < 8, which does not import under pandas 3; ``docs/ablations.md``); its
``aggregate_iqm`` and ``probability_of_improvement`` gave exactly these functions' estimates on 200 random
arrays.

Scores are ``(runs, tasks)`` arrays: one row per seed, one column per task (a map, or "held-out random maps").

* :func:`iqm` — interquartile mean: the mean of the middle 50 % of all run×task scores (scipy's ``trim_mean``
  with 25 % cut at each end), robust to outlier runs yet efficient;
* :func:`stratified_bootstrap_ci` — percentile confidence interval of any aggregate, resampling runs with
  replacement independently within each task;
* :func:`probability_of_improvement` — P(X > Y): the chance that a run of algorithm X beats a run of Y on a
  task, averaged over tasks (ties count ½), with its bootstrap interval.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _as_2d(scores: Array | list[float] | list[list[float]]) -> Array:
    a = np.asarray(scores, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"scores must be a non-empty (runs, tasks) array, got shape {a.shape}")
    return a


def iqm(scores: Array | list[float] | list[list[float]]) -> float:
    """Interquartile mean of all scores: trim 25 % from each end (fractional trimming, like rliable/scipy)."""
    from scipy.stats import trim_mean

    return float(trim_mean(_as_2d(scores).reshape(-1), proportiontocut=0.25))


def mean(scores: Array | list[float] | list[list[float]]) -> float:
    """Plain mean of all scores."""
    return float(_as_2d(scores).mean())


def median(scores: Array | list[float] | list[list[float]]) -> float:
    """Median of all scores."""
    return float(np.median(_as_2d(scores)))


@dataclass(frozen=True)
class Interval:
    """A point estimate with a confidence interval."""

    estimate: float
    low: float
    high: float

    def fmt(self, digits: int = 3) -> str:
        """``est [low, high]``."""
        return f"{self.estimate:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


def stratified_bootstrap_ci(
    scores: Array | list[float] | list[list[float]],
    statistic: Callable[[Array], float] = iqm,
    *,
    reps: int = 2000,
    confidence: float = 0.95,
    rng: np.random.Generator | None = None,
) -> Interval:
    """Percentile bootstrap interval of ``statistic``, resampling runs within each task."""
    a = _as_2d(scores)
    gen = rng if rng is not None else np.random.default_rng(0)
    n, m = a.shape
    stats = np.empty(reps)
    cols = np.arange(m)[None, :]
    for r in range(reps):
        idx = gen.integers(0, n, size=(n, m))
        stats[r] = statistic(a[idx, cols])
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return Interval(statistic(a), float(lo), float(hi))


def _poi(x: Array, y: Array) -> float:
    per_task = []
    for t in range(x.shape[1]):
        xi = x[:, t][:, None]
        yj = y[:, t][None, :]
        per_task.append(float(np.mean((xi > yj) + 0.5 * (xi == yj))))
    return float(np.mean(per_task))


def probability_of_improvement(
    x: Array | list[float] | list[list[float]],
    y: Array | list[float] | list[list[float]],
    *,
    reps: int = 2000,
    confidence: float = 0.95,
    rng: np.random.Generator | None = None,
) -> Interval:
    """P(X > Y) averaged over tasks, with a stratified bootstrap interval (both groups resampled)."""
    a, b = _as_2d(x), _as_2d(y)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"x and y must have the same tasks, got {a.shape[1]} and {b.shape[1]}")
    gen = rng if rng is not None else np.random.default_rng(0)
    n, k, m = a.shape[0], b.shape[0], a.shape[1]
    cols = np.arange(m)[None, :]
    stats = np.empty(reps)
    for r in range(reps):
        stats[r] = _poi(a[gen.integers(0, n, size=(n, m)), cols], b[gen.integers(0, k, size=(k, m)), cols])
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return Interval(_poi(a, b), float(lo), float(hi))


def paired_improvement(
    improved: Array | list[float],
    *,
    reps: int = 2000,
    confidence: float = 0.95,
    rng: np.random.Generator | None = None,
) -> Interval:
    """P(a run improved on its own start): the mean of per-run outcomes (1 improved, ½ tied, 0 worse), with a
    percentile bootstrap interval over runs. For paired comparisons (a fine-tuned policy against the clone it
    started from, seed by seed), where :func:`probability_of_improvement`'s all-pairs count would ignore the
    pairing."""
    a = np.asarray(improved, dtype=np.float64).reshape(-1)
    if a.size == 0:
        raise ValueError("paired_improvement needs at least one run")
    if np.any((a != 0.0) & (a != 0.5) & (a != 1.0)):
        raise ValueError("paired outcomes must be 0, 0.5 or 1")
    gen = rng if rng is not None else np.random.default_rng(0)
    stats = a[gen.integers(0, a.size, size=(reps, a.size))].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return Interval(float(a.mean()), float(lo), float(hi))


def outcome(after: float, before: float, higher_is_better: bool = True) -> float:
    """1 if ``after`` is better than ``before``, ½ if equal, 0 if worse."""
    if after == before:
        return 0.5
    return 1.0 if (after > before) == higher_is_better else 0.0
