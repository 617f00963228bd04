"""Shared fixtures: small hand-made maps and a seeded generator."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from demo_rl.maps.model import MazeMap, Pose


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


@pytest.fixture
def open_map() -> MazeMap:
    """A 60 × 20 m arena without obstacles: start on the left facing +x, goal on the right."""
    return MazeMap("open", (60.0, 20.0), Pose(5.0, 10.0, 0.0), (55.0, 10.0), ())


@pytest.fixture
def box_map() -> MazeMap:
    """One 20 × 20 m box between start and goal."""
    box = np.array([[40.0, 40.0], [60.0, 40.0], [60.0, 60.0], [40.0, 60.0]])
    return MazeMap("box", (100.0, 100.0), Pose(10.0, 50.0, 0.0), (90.0, 50.0), (box,))


@pytest.fixture
def map_dict() -> dict:
    return {
        "name": "tiny",
        "size": [40, 30],
        "start": {"x": 4, "y": 15, "heading": 0},
        "goal": {"x": 36, "y": 15},
        "obstacles": [[[18, 0], [22, 0], [22, 20], [18, 20]]],
    }


@pytest.fixture
def map_file(tmp_path: Path, map_dict: dict) -> Path:
    p = tmp_path / "tiny.json"
    p.write_text(json.dumps(map_dict))
    return p


@pytest.fixture(autouse=True, scope="session")
def _reference_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """References (:mod:`demo_rl.reference`) are cached in a temporary folder, never in the user's cache."""
    import os

    os.environ["DEMO_RL_CACHE"] = str(tmp_path_factory.mktemp("cache"))


@pytest.fixture(autouse=True)
def _fresh_map_cache() -> Iterator[None]:
    """Each test starts with an empty process-wide map cache (:data:`demo_rl.envs.mapcache.MAP_CACHE`), so that no
    test sees maps another made (a test may generate them with a patched generator)."""
    from demo_rl.envs.mapcache import MAP_CACHE

    MAP_CACHE.clear()
    yield
    MAP_CACHE.clear()
