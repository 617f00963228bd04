import itertools

import numpy as np
import pytest

from demo_rl.ablate.factorial import fractional_design, full_factorial, main_effects
from demo_rl.errors import ConfigError


def test_full_factorial_order() -> None:
    m = full_factorial(2)
    assert m.tolist() == [[-1, -1], [1, -1], [-1, 1], [1, 1]]


@pytest.mark.parametrize(
    "k, resolution, runs",
    [(3, 3, 4), (4, 4, 8), (5, 3, 8), (5, 5, 16), (6, 4, 16), (7, 3, 8), (3, 4, 8)],
)
def test_textbook_run_counts(k: int, resolution: int, runs: int) -> None:
    d = fractional_design([f"F{i}" for i in range(k)], resolution)
    assert d.runs == runs and d.resolution >= resolution
    m = d.matrix
    # Balanced and orthogonal main-effect columns.
    assert np.all(m.sum(axis=0) == 0)
    for a, b in itertools.combinations(range(k), 2):
        assert int((m[:, a] * m[:, b]).sum()) == 0
    # Every added column equals the product of its generator's base columns.
    for f, base in d.generators.items():
        col = m[:, d.factors.index(f)]
        prod = np.prod(np.stack([m[:, d.factors.index(b)] for b in base]), axis=0)
        assert np.array_equal(col, prod)


def test_half_fraction_of_three_factors_is_c_equals_ab() -> None:
    d = fractional_design(["A", "B", "C"], 3)
    assert d.generators == {"C": ("A", "B")}
    assert d.defining_words() == [frozenset({"A", "B", "C"})]


def test_main_effects_recover_a_known_model() -> None:
    d = fractional_design(["A", "B", "C", "D"], 4)
    rng = np.random.default_rng(7)  # fixed noise; a 95 % interval misses 1 time in 20 for another draw
    # y = 10 + 3·A − 2·C + noise, 4 replicates per run.
    a, c = d.matrix[:, 0], d.matrix[:, 2]
    y = (10 + 3 * a - 2 * c)[:, None] + rng.normal(0, 0.1, size=(d.runs, 4))
    eff = {e.factor: e for e in main_effects(d, y)}
    assert eff["A"].effect == pytest.approx(6.0, abs=0.15) and eff["C"].effect == pytest.approx(-4.0, abs=0.15)
    assert eff["A"].low < 6.0 < eff["A"].high
    assert eff["B"].low < 0 < eff["B"].high and eff["D"].low < 0 < eff["D"].high


def test_main_effects_hand_computed_without_replicates() -> None:
    d = fractional_design(["A", "B"], 3)  # 2 factors: full 2^2
    y = np.array([1.0, 3.0, 2.0, 6.0])  # runs (-,-), (+,-), (-,+), (+,+)
    eff = {e.factor: e for e in main_effects(d, y)}
    assert eff["A"].effect == pytest.approx((3 + 6) / 2 - (1 + 2) / 2)
    assert eff["B"].effect == pytest.approx((2 + 6) / 2 - (1 + 3) / 2)
    assert np.isnan(eff["A"].low)


def test_bad_designs() -> None:
    with pytest.raises(ConfigError, match="at least 2 factors"):
        fractional_design(["A"])
    with pytest.raises(ConfigError, match="resolution"):
        fractional_design(["A", "B", "C"], 2)
