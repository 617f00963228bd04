"""``demo-rl maps reference`` and ``demo-rl evaluate --agent reference``."""

from __future__ import annotations

from pathlib import Path

import pytest

from demo_rl.cli.app import main
from demo_rl.maps.builtin import builtin_map
from demo_rl.reference.build import reference_for


def test_maps_reference_prints_and_draws(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["maps", "reference", "C", "--vehicle", "drone", "--plot", str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("C (drone): reference ") and "lower bound" in out and "turnaround" in out
    assert (tmp_path / "c.png").stat().st_size > 10_000


def test_the_reference_agent_drives_its_tracked_time(capsys: pytest.CaptureFixture[str]) -> None:
    ref = reference_for(builtin_map("C"), "drone")
    assert main(["evaluate", "--agent", "reference", "--vehicle", "drone", "--maps", "C", "--quiet"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("C "))
    assert f"{ref.reference_s:.2f}" in row.split("|")[1] and "1.00" in row.split("|")[1]  # ×REF of itself: 1
    assert "×REF" in out
