"""summarize / format_stats: what `demos info` reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from demo_rl.data import DemoWriter, format_stats, load_demos, summarize
from demo_rl.data.testing import synthetic_metadata, write_episode


def test_summarize(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    rng = np.random.default_rng(0)
    with DemoWriter(path, synthetic_metadata()) as w:
        write_episode(w, rng, steps=20, participant="alice", map_spec="A")
        write_episode(w, rng, steps=40, participant="alice", map_spec="B", success=False)
        write_episode(
            w, rng, steps=10, participant="", driver="heuristic", with_keys=False, map_spec='{"name": "random-d3"}'
        )
    demos = load_demos(path)
    stats = summarize(demos)
    assert (stats.episodes, stats.steps) == (3, 70)
    assert stats.success_rate == pytest.approx(2 / 3)
    assert (stats.time_mean_s, stats.time_min_s, stats.time_max_s) == pytest.approx((70 / 60, 0.5, 2.0))
    assert stats.participants == {"alice": 2, "": 1}
    assert stats.drivers == {"human": 2, "heuristic": 1}
    assert stats.maps == {"A": 1, "B": 1, "random-d3": 1}
    assert stats.with_key_states == 2
    text = format_stats(demos, stats)
    assert "episodes: 3   steps: 70   success: 66.7%" in text
    assert "time per episode: mean 1.17 s, min 0.50 s, max 2.00 s" in text
    assert "participants: alice (2), (none) (1)" in text and "maps: A (1), B (1), random-d3 (1)" in text


def test_summarize_empty(tmp_path: Path) -> None:
    path = tmp_path / "e.h5"
    DemoWriter(path, synthetic_metadata()).close()
    stats = summarize(load_demos(path))
    assert stats.episodes == 0 and stats.success_rate is None and stats.time_mean_s is None
    assert "success: -" in format_stats(load_demos(path), stats)
