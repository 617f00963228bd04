"""Fixtures of the recorder tests: small maps whose goal is reached by simple key sequences."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

TINY_MAP: dict[str, Any] = {
    "name": "tiny",
    "size": [48, 28],
    "start": {"x": 5, "y": 18, "heading": 0},
    "goal": {"x": 30, "y": 12},
    "goal_radius": 7,
    "obstacles": [[[14, 2], [20, 2], [20, 8], [14, 8]]],
}
"""Start facing +x, a wide goal ahead and a little to the right: holding W (with a short W+D) reaches it."""


@pytest.fixture
def tiny_map_file(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(TINY_MAP), encoding="utf-8")
    return path


BEND_MAP: dict[str, Any] = {
    "name": "bend",
    "size": [90, 40],
    "start": {"x": 5, "y": 32, "heading": 0},
    "goal": {"x": 40, "y": 5},
    "goal_radius": 26,
    "obstacles": [[[60, 34], [70, 34], [70, 38], [60, 38]]],
}
"""Holding W alone never reaches the goal (the straight line stays 1 m outside it); after 0.6–3 s of W, a
right turn of 0.3–1.5 rad (W+D) and W again reach it without a crash (checked offline over those ranges),
so the browser test tolerates slow page input on a busy machine."""


@pytest.fixture
def bend_map_file(tmp_path: Path) -> Path:
    path = tmp_path / "bend.json"
    path.write_text(json.dumps(BEND_MAP), encoding="utf-8")
    return path
