"""Small maps for the driver tests (episodes of a few simulated seconds)."""

from __future__ import annotations

import numpy as np
import pytest

from demo_rl.maps.model import MazeMap, Pose

WALL = np.array([[18.0, 0.0], [22.0, 0.0], [22.0, 20.0], [18.0, 20.0]])


@pytest.fixture
def wall_map() -> MazeMap:
    """40 × 30 m: a wall from the bottom up to y = 20 between start and goal, so the route goes over it."""
    return MazeMap("wall", (40.0, 30.0), Pose(4.0, 15.0, 0.0), (36.0, 15.0), (WALL,))


@pytest.fixture
def backwards_map() -> MazeMap:
    """The wall map with the vehicle starting 6 m from the left wall, facing it."""
    return MazeMap("backwards", (40.0, 30.0), Pose(6.0, 15.0, np.pi), (36.0, 15.0), (WALL,))
