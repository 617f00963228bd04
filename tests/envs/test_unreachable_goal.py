"""A map whose goal cannot be reached is one line naming its file (issue 34): from the env and from evaluate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from demo_rl.cli.app import main
from demo_rl.envs.car import CarMazeEnv
from demo_rl.errors import PlanningError

WALLED = {
    "name": "walled",
    "size": [60, 30],
    "start": {"x": 5, "y": 15, "heading": 0},
    "goal": {"x": 50, "y": 15},
    "obstacles": [[[40, 0], [42, 0], [42, 30], [40, 30]]],
}
"""A wall across the whole arena between start and goal."""


def test_an_unreachable_goal_names_the_map_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "walled.json"
    path.write_text(json.dumps(WALLED))
    env = CarMazeEnv(map=str(path))
    with pytest.raises(PlanningError, match=rf"^{path}: the goal is unreachable for the car: no path"):
        env.reset(seed=0)
    env.close()
    assert main(["evaluate", "--agent", "heuristic", "--vehicle", "car", "--maps", str(path), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: the goal is unreachable for the car"), err
