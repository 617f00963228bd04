"""``record --perturb`` without a browser: the settings, the HUD's indicator, the CLI option."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from demo_rl.cli.record import ready_lines
from demo_rl.data.perturb import PerturbConfig
from demo_rl.errors import ConfigError
from demo_rl.record.config import RecorderConfig
from demo_rl.record.panel import PERTURBING, HudView, format_hud

VIEW = HudView(
    recording=True, paused=False, speed=1.0, time_s=2.0, checkpoints_passed=0, checkpoints_total=3, collisions=0,
    saved_session=0, saved_file=0, map_label="A", difficulty=None, participant="", loop_hz=20.0,
)  # fmt: skip


def test_hud_shows_the_level_and_says_when_it_perturbs() -> None:
    assert "Perturb" not in format_hud(VIEW) and PERTURBING not in format_hud(VIEW)
    level = format_hud(dataclasses.replace(VIEW, perturb_level=0.5))
    assert "| Perturb | level 0.5 |" in level and PERTURBING not in level
    now = format_hud(dataclasses.replace(VIEW, perturb_level=0.5, perturbing=True))
    assert now.splitlines()[0] == f"### ● REC — recording · {PERTURBING}" and f"**{PERTURBING}**" in now


def test_perturb_is_for_keyboard_recording_only(tmp_path: Path) -> None:
    strong = PerturbConfig(level=1.0)
    cfg = RecorderConfig(out=tmp_path / "a.h5", perturb=strong)
    assert any("perturbing the applied action at level 1" in line for line in ready_lines(cfg, "http://x", 0))
    with pytest.raises(ConfigError, match="without --assist"):
        RecorderConfig(out=tmp_path / "a.h5", agent="heuristic", perturb=strong)
    with pytest.raises(ConfigError, match="without --assist"):
        RecorderConfig(out=None, agent="heuristic", perturb=strong)
    assert RecorderConfig(out=tmp_path / "a.h5", agent="heuristic", perturb=PerturbConfig()).mode == "assist"
