"""Evaluation runs: complete records, DNF as the time limit, determinism, random-map seeds, plots and videos."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import demo_rl.evaluate.evaluation as evaluation
import demo_rl.maps.generator as generator
from demo_rl.evaluate import (
    EVAL_SEED_OFFSET,
    EpisodeRecord,
    EvaluationConfig,
    evaluate,
    format_table,
    summaries_by_map,
    summaries_of_random,
    write_json,
)
from demo_rl.maps.io import load_map, save_map
from demo_rl.maps.model import MazeMap
from demo_rl.planning.lower_bound import lower_bound_s

FIELDS = {
    "map",
    "vehicle",
    "agent",
    "seed",
    "success",
    "time_s",
    "collisions",
    "checkpoints_passed",
    "checkpoints_total",
    "path_length_m",
    "lower_bound_s",
    "reference_s",
    "ratio_to_reference",
}


@pytest.fixture
def wall_file(tmp_path: Path, wall_map: MazeMap) -> Path:
    return save_map(wall_map, tmp_path / "wall.json")


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_heuristic_records_are_complete(vehicle: str, wall_file: Path, tmp_path: Path) -> None:
    result = evaluate(EvaluationConfig(vehicle=vehicle, maps=(str(wall_file),), episodes=2))
    assert [r.episode for r in result.records] == [0, 1]
    for r in result.records:
        d = r.to_dict()
        assert set(d) >= FIELDS
        assert r.map == "wall" and r.vehicle == vehicle and r.agent == "heuristic"
        assert r.success and r.collisions == 0 and r.checkpoints_passed == r.checkpoints_total
        assert r.lower_bound_s == pytest.approx(lower_bound_s(load_map(wall_file), vehicle), abs=1e-6)
        assert r.lower_bound_s < r.time_s < 150.0
        assert r.ratio_to_lower_bound == pytest.approx(r.time_s / r.lower_bound_s, rel=1e-5)
        assert r.reference_s is not None and r.lower_bound_s <= r.reference_s
        assert r.ratio_to_reference == pytest.approx(r.time_s / r.reference_s, rel=1e-5)
        assert r.seed == EVAL_SEED_OFFSET + r.episode
    out = write_json(tmp_path / "out.json", result.records, {"vehicle": vehicle})
    doc = json.loads(out.read_text())
    assert len(doc["episodes"]) == 2 and doc["summary"][0]["success_rate"] == 1.0
    assert doc["summary"][0]["episodes"] == 2


class Idle:
    """An agent that never moves."""

    def reset(self, env: gym.Env[Any, Any]) -> None:
        pass

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        return np.zeros(2, dtype=np.float32)


def test_did_not_finish_counts_as_the_time_limit(wall_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(evaluation, "load_agent", lambda spec, vehicle, env: Idle())
    (r,) = evaluate(EvaluationConfig(vehicle="drone", agents=("idle",), maps=(str(wall_file),))).records
    assert not r.success and r.time_s == 150.0 and r.steps == 3000
    assert r.ratio_to_lower_bound is None  # a DNF has no ratio to the lower bound
    table = format_table([r], ["idle"])
    row = table.splitlines()[3]
    assert row.split("|")[1].split() == ["DNF", "0%", "—", "—"], row  # no ×LB, ×REF made of the 150 s limit
    assert f"{150.0 / r.lower_bound_s:.2f}" not in table
    assert "mean over the finished episodes only" in table


def test_same_agent_map_and_seed_give_the_same_record(wall_file: Path) -> None:
    config = EvaluationConfig(
        vehicle="car", agents=("heuristic-quantised",), maps=(str(wall_file),), unexpected_obstacles=1, seed=7
    )
    first, second = evaluate(config).records, evaluate(config).records
    assert first == second
    assert first[0].seed == 7 + EVAL_SEED_OFFSET


def test_random_maps_use_held_out_seeds(monkeypatch: pytest.MonkeyPatch) -> None:
    made: list[int] = []
    real = generator.generate_map_and_plan

    def small_map(seed: int, difficulty: float, vehicle: str, config: Any = None) -> tuple[MazeMap, Any]:
        import dataclasses

        from demo_rl.maps.generator import GeneratorConfig

        made.append(seed)
        return real(seed, difficulty, vehicle, dataclasses.replace(config or GeneratorConfig(), size=(40.0, 40.0)))

    monkeypatch.setattr(generator, "generate_map_and_plan", small_map)
    result = evaluate(EvaluationConfig(vehicle="drone", random_maps=2, difficulty=0.3, seed=5))
    assert made == [5 + EVAL_SEED_OFFSET, 6 + EVAL_SEED_OFFSET]
    assert [r.map_seed for r in result.records] == made and all(r.difficulty == 0.3 for r in result.records)
    assert all(r.success for r in result.records)
    assert "random(d=0.3)" in format_table(result.records, ["heuristic"])
    serp = evaluate(EvaluationConfig(vehicle="drone", random_maps=2, difficulty=0.3, seed=5, serpentine_fraction=1.0))
    assert all(r.map.startswith("serpentine-") for r in serp.records) and all(r.success for r in serp.records)
    from demo_rl.errors import ConfigError

    with pytest.raises(ConfigError, match="serpentine"):
        EvaluationConfig(vehicle="drone", random_maps=2, serpentine_fraction=2.0)


def test_plots_and_videos_are_written(wall_file: Path, tmp_path: Path) -> None:
    result = evaluate(
        EvaluationConfig(
            vehicle="car", maps=(str(wall_file),), plot_dir=tmp_path / "plots", video_dir=tmp_path / "videos"
        )
    )
    (plot,) = result.plots
    (video,) = result.videos
    assert plot == tmp_path / "plots" / "wall_heuristic.png" and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert video.stem == "wall_heuristic_ep0" and video.suffix in (".gif", ".mp4") and video.stat().st_size > 1000


def test_side_by_side_summary_and_table(wall_file: Path) -> None:
    records = evaluate(
        EvaluationConfig(
            vehicle="car", agents=("heuristic", "heuristic-quantised", "heuristic"), maps=(str(wall_file),)
        )
    ).records
    assert [r.agent for r in records] == ["heuristic", "heuristic-quantised", "heuristic#2"]
    summaries = summaries_by_map(records)
    assert [s.agent for s in summaries] == ["heuristic", "heuristic-quantised", "heuristic#2"]
    assert records[0] == dataclasses.replace(records[2], agent="heuristic")
    lines = format_table(records, ["heuristic", "heuristic-quantised", "heuristic#2"]).splitlines()
    assert lines[3].startswith("wall") and lines[3].count("100%") == 3


def test_summary_of_a_group() -> None:
    def rec(t: float, ok: bool) -> EpisodeRecord:
        return EpisodeRecord("m", "car", "a", 0, 0, ok, t, 1, 3, 5, 10.0, 5.0, t / 5.0, 100)

    (s,) = summaries_by_map([rec(10.0, True), rec(150.0, False)])
    assert s.success_rate == 0.5 and s.mean_time_s == 80.0 and s.best_time_s == 10.0
    # The DNF's ratio (150 s / 5 s) is left out: the mean ratio is the finished episode's, 10 / 5.
    assert s.ratio_to_lower_bound == 2.0 and s.finished == 1
    assert s.mean_collisions == 1.0 and s.episodes == 2


def test_random_groups_average_the_ratio_over_finished_episodes_of_all_maps() -> None:
    def rec(map_seed: int, t: float, ok: bool, bound: float) -> EpisodeRecord:
        return EpisodeRecord(
            f"random-{map_seed}", "car", "a", 0, 0, ok, t, 0, 3, 3, 10.0, bound, t / bound if ok else None, 100,
            map_seed=map_seed, difficulty=1.0,
        )  # fmt: skip

    records = [rec(1, 10.0, True, 5.0), rec(2, 150.0, False, 4.0), rec(3, 12.0, True, 4.0)]
    (group,) = summaries_of_random(records)
    assert group.ratio_to_lower_bound == pytest.approx((2.0 + 3.0) / 2) and group.finished == 2
    assert group.mean_time_s == pytest.approx(172.0 / 3)  # the DNF still counts as 150 s in the time
    lines = format_table(records, ["a"]).splitlines()
    assert lines[3].startswith("random(d=1)") and lines[3].rstrip().endswith("2.50*"), lines[3]
    assert "* some did not" in lines[-1]
    assert all(not line.startswith("×LB") for line in format_table(records[:1], ["a"]).splitlines())
    (none,) = summaries_of_random([records[1]])
    assert none.ratio_to_lower_bound is None and none.finished == 0
