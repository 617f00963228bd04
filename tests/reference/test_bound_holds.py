"""No driver, agent or reference ever beats the lower bound: a few random maps here, 100 per vehicle when slow."""

from __future__ import annotations

from pathlib import Path

import pytest

from demo_rl.bench.references import benchmark_maps, reference_row

MODELS = Path(__file__).resolve().parents[2] / "models"
SHIPPED = {
    "car": [str(MODELS / "car.zip"), str(MODELS / "baselines" / "car_ppo.zip")],
    "drone": [str(MODELS / "drone.zip"), str(MODELS / "baselines" / "drone_ppo.zip")],
}


def _check(vehicle: str, maps: int, agents: list[str], builtin: bool) -> None:
    bad: list[str] = []
    for m in benchmark_maps(vehicle, builtin, maps, 1.0, 0):
        row = reference_row(m, vehicle, agents, cached=True)
        assert row.reference_s is not None, row.status
        bad += row.violations()
    assert not bad


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_nothing_beats_the_bound_on_random_maps(vehicle: str) -> None:
    _check(vehicle, 3, ["heuristic"], builtin=False)


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_the_shipped_agent_does_not_beat_the_bound_on_c(vehicle: str) -> None:
    from demo_rl.maps.builtin import builtin_map

    row = reference_row(builtin_map("C"), vehicle, SHIPPED[vehicle][:1], cached=True)
    assert not row.violations()


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_nothing_beats_the_bound_on_100_random_maps_and_a_to_e(vehicle: str) -> None:
    _check(vehicle, 100, ["heuristic", *SHIPPED[vehicle]], builtin=True)
