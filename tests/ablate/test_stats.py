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


def test_paired_improvement_hand_computed() -> None:
    from demo_rl.ablate.stats import outcome, paired_improvement

    runs = [outcome(0.6, 0.4), outcome(0.5, 0.5), outcome(0.3, 0.4), outcome(9.0, 10.0, higher_is_better=False)]
    assert runs == [1.0, 0.5, 0.0, 1.0]
    iv = paired_improvement(runs, reps=4000)
    assert iv.estimate == 0.625 and 0.0 <= iv.low < 0.625 < iv.high <= 1.0
    # Every run improved: the interval is degenerate at 1.
    assert paired_improvement([1.0] * 5).low == 1.0
    with pytest.raises(ValueError, match=r"0, 0\.5 or 1"):
        paired_improvement([0.3])


def test_time_ratio_counts_only_maps_both_finished() -> None:
    from demo_rl.ablate.report import time_ratio

    def ev(times: list[float | None]) -> dict[str, list[dict[str, object]]]:
        rows = [{"success": t is not None, "time_s": 150.0 if t is None else t} for t in times]
        return {"maps": rows[:1], "random": rows[1:]}

    ratio, n = time_ratio(ev([10.0, 20.0, None, 5.0]), ev([20.0, 10.0, 8.0, None]))
    assert n == 2 and ratio == pytest.approx(1.0)  # 0.5 and 2.0: geometric mean 1
    assert time_ratio(ev([None]), ev([3.0])) == (pytest.approx(float("nan"), nan_ok=True), 0)
