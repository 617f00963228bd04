"""Fixtures for the demo-file tests: synthetic car-like metadata (22-dim obs, 2-dim actions) and files."""

from __future__ import annotations

from pathlib import Path

import pytest

from demo_rl.data.schema import DemoMetadata
from demo_rl.data.testing import synthetic_metadata, write_synthetic_demos


@pytest.fixture
def meta() -> DemoMetadata:
    return synthetic_metadata()


@pytest.fixture
def demo_file(tmp_path: Path) -> Path:
    """A valid file with 3 episodes of 10 steps (episodes 0 and 1 successful, 2 truncated)."""
    return write_synthetic_demos(tmp_path / "demos.h5", episodes=3, steps=10)
