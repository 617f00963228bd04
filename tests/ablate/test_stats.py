import numpy as np
import pytest

from demo_rl.ablate.stats import iqm, probability_of_improvement, stratified_bootstrap_ci


def test_iqm_hand_computed() -> None:
    # 8 scores: drop the 2 lowest and 2 highest, mean of the middle 4.
    assert iqm([1, 2, 3, 4, 5, 6, 7, 100]) == pytest.approx((3 + 4 + 5 + 6) / 4)
    # 2 runs × 2 tasks = 4 scores: middle two.
    assert iqm([[0.0, 10.0], [2.0, 4.0]]) == pytest.approx((2 + 4) / 2)
    # 5 scores: 25 % of 5 = 1.25 → scipy cuts 1 from each end.
    assert iqm([5, 1, 4, 2, 3]) == pytest.approx(3.0)


def test_bootstrap_interval_contains_estimate_and_shrinks_with_more_runs() -> None:
    rng = np.random.default_rng(1)
    small = rng.normal(0.5, 0.1, size=(5, 1))
    big = rng.normal(0.5, 0.1, size=(80, 1))
    a = stratified_bootstrap_ci(small, reps=1000)
    b = stratified_bootstrap_ci(big, reps=1000)
    assert a.low <= a.estimate <= a.high and b.low <= b.estimate <= b.high
    assert (b.high - b.low) < (a.high - a.low)


def test_bootstrap_of_constant_scores_is_degenerate() -> None:
    ci = stratified_bootstrap_ci([[0.7, 0.7]] * 4, reps=200)
    assert ci.estimate == ci.low == ci.high == pytest.approx(0.7)


def test_bootstrap_is_stratified_by_task() -> None:
    # Task 0 is always 0, task 1 always 1: every resample keeps one of each per run, so the mean is 0.5 exactly.
    from demo_rl.ablate.stats import mean

    ci = stratified_bootstrap_ci([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]], statistic=mean, reps=300)
    assert ci.low == ci.high == pytest.approx(0.5)


def test_probability_of_improvement_hand_computed() -> None:
    # x = [1, 3], y = [2, 2]: pairs (1>2 no, 1>2 no, 3>2 yes, 3>2 yes) → 0.5.
    assert probability_of_improvement([1, 3], [2, 2]).estimate == pytest.approx(0.5)
    # Ties count one half.
    assert probability_of_improvement([1, 1], [1, 1]).estimate == pytest.approx(0.5)
    assert probability_of_improvement([5, 6], [1, 2]).estimate == pytest.approx(1.0)
    # Two tasks averaged: task 0 → 1.0, task 1 → 0.0.
    assert probability_of_improvement([[5, 0], [6, 0]], [[1, 1], [2, 1]]).estimate == pytest.approx(0.5)
    ci = probability_of_improvement([5, 6, 7], [1, 2, 3])
    assert ci.low == ci.high == 1.0
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement([[1, 2]], [[1]])
