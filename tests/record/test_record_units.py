"""Unit tests of the recorder's pieces: config and text cleaning, scene geometry, HUD text, tick clock."""

from __future__ import annotations

import math
import threading
import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from demo_rl.errors import ConfigError
from demo_rl.record.commands import Command
from demo_rl.record.config import (
    MAX_PARTICIPANT_LEN,
    RecorderConfig,
    clean_participant,
    default_out_path,
    safe_filename,
)
from demo_rl.record.page import keys_script
from demo_rl.record.panel import HudView, format_hud, format_role
from demo_rl.record.scene import CAMERA_FOV, border_walls, disc, extrude, top_down_camera
from demo_rl.record.timing import TickClock


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("alice", "alice"),
        ("../../etc/passwd", "etc_passwd"),
        ("..", "anonymous"),
        ("", "anonymous"),
        ("-rf /", "rf"),
        (".hidden", "hidden"),
        ("Zoë Ünal", "Zoe_Unal"),
        ("a b\tc\nd", "a_b_c_d"),
        ("名前", "anonymous"),
        ("x" * 200, "x" * 64),
    ],
)
def test_safe_filename(text: str, expected: str) -> None:
    assert safe_filename(text) == expected


def test_default_out_path_is_sanitised() -> None:
    p = default_out_path("../Bob Smith/..", "car")
    assert p == Path("demos/Bob_Smith-car.h5")
    assert default_out_path("", "drone") == Path("demos/anonymous-drone.h5")


def test_clean_participant() -> None:
    assert clean_participant("  Ada\x00\x1b[31m  Lovelace\n") == "Ada[31m Lovelace"
    assert clean_participant("e\u0301") == "é"  # NFC
    assert len(clean_participant("y" * 500)) == MAX_PARTICIPANT_LEN


def test_recorder_config_validation(tmp_path: Path) -> None:
    cfg = RecorderConfig(out=tmp_path / "a.h5", participant=" Eve\t ")
    assert cfg.participant == "Eve" and cfg.random_map and cfg.host == "127.0.0.1"
    for kw, match in [
        ({"vehicle": "boat"}, "vehicle"),
        ({"difficulty": 1.5}, "difficulty"),
        ({"difficulty": math.nan}, "difficulty"),
        ({"port": -1}, "port"),
        ({"max_episodes": 0}, "max_episodes"),
        ({"time_limit_s": 0.0}, "time limit"),
        ({"map": " "}, "map"),
    ]:
        with pytest.raises(ConfigError, match=match):
            RecorderConfig(out=tmp_path / "a.h5", **kw)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"\.h5"):
        RecorderConfig(out=tmp_path / "a.txt")


def test_unknown_command_rejected() -> None:
    with pytest.raises(ValueError, match="unknown recorder command"):
        Command("explode")


def test_extrude_is_closed_and_faces_outward() -> None:
    concave = np.array([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]], float)  # an arrow head, clockwise below
    for poly in (concave, concave[::-1]):
        verts, faces = extrude([poly], 2.0)
        assert verts.dtype == np.float32 and faces.dtype == np.uint32
        tri = verts[faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        top = np.isclose(tri[:, :, 2], 2.0).all(axis=1)
        assert np.all(normals[top][:, 2] > 0)  # top faces up
        # Top area equals the polygon's area.
        assert 0.5 * np.linalg.norm(normals[top], axis=1).sum() == pytest.approx(10.0)
        side = ~top
        assert side.sum() == 2 * len(poly)
        centre_to_face = tri[side].mean(axis=1)[:, :2] - poly.mean(axis=0)
        outward = np.einsum("ij,ij->i", normals[side][:, :2], centre_to_face)
        # Every wall's normal points away from the inside (test on the convex hull part: all but the notch).
        assert (outward > 0).sum() >= len(outward) - 4
    v, f = extrude([], 1.0)
    assert v.shape == (0, 3) and f.shape == (0, 3)


def test_disc_and_walls() -> None:
    v, f = disc(2.0, 16)
    assert v.shape == (17, 3) and f.shape == (16, 3)
    np.testing.assert_allclose(np.linalg.norm(v[1:, :2], axis=1), 2.0, rtol=1e-6)
    walls = border_walls(10.0, 5.0)
    assert len(walls) == 4
    assert min(w[:, 0].min() for w in walls) < 0 and max(w[:, 1].max() for w in walls) > 5.0


@pytest.mark.parametrize(("w", "h", "aspect"), [(110, 60, 1.33), (80, 80, 1.6), (40, 200, 2.0)])
def test_top_down_camera_sees_the_whole_arena(w: float, h: float, aspect: float) -> None:
    pose = top_down_camera(w, h, aspect)
    x, y, z = pose.position
    assert (x, y) == (w / 2, h / 2) and pose.look_at == (w / 2, h / 2, 0.0)
    assert pose.up == (0.0, 1.0, 0.0) and pose.fov == CAMERA_FOV
    half_h = z * math.tan(CAMERA_FOV / 2)
    assert half_h >= h / 2 and half_h * aspect >= w / 2
    assert half_h < h or half_h * aspect < w  # fitted, not far away


def test_hud_and_role_text() -> None:
    view = HudView(
        recording=True,
        paused=False,
        speed=12.34,
        time_s=3.21,
        checkpoints_passed=4,
        checkpoints_total=9,
        collisions=1,
        saved_session=2,
        saved_file=7,
        map_label="random-d0.50-s1",
        difficulty=0.5,
        participant="",
        loop_hz=19.98,
        max_episodes=5,
        time_left_s=42.0,
    )
    text = format_hud(view)
    for part in ("REC", "12.3 m/s", "3.2 s", "4 / 9", "| Collisions | 1 |", "2 / 5", "| 7 |", "0.50", "20.0 Hz"):
        assert part in text, part
    paused = format_hud(HudView(**{**view.__dict__, "recording": False, "paused": True, "finished": None}))
    assert "Not recording" in paused and "paused" in paused
    assert "Session ended (max episodes)" in format_hud(HudView(**{**view.__dict__, "finished": "max episodes"}))
    assert "Last:" not in text
    note = format_hud(HudView(**{**view.__dict__, "message": "saved episode 3 of the file: kept_as *not* finished"}))
    assert "**Last:** saved episode 3 of the file: kept\\_as \\*not\\* finished\n" in note
    assert "drive" in format_role("driver") and "Watching" in format_role("watcher")
    assert "connecting" in format_role("offline")
    # watch: the agent drives; the tab only controls it
    assert "You drive" not in format_role("driver", "watch") and "agent drives" in format_role("driver", "watch")
    assert "controls" in format_role("watcher", "watch")


def test_tick_clock_keeps_rate_and_reports_jitter() -> None:
    clock = TickClock(0.01)
    stop = threading.Event()
    n = 0
    t0 = time.perf_counter()
    while n < 30 and clock.wait(stop):
        n += 1
        if n == 15:
            time.sleep(0.03)  # a slow tick: the next ones catch up on the grid
        clock.done()
    elapsed = time.perf_counter() - t0
    assert elapsed == pytest.approx(0.29, abs=0.05)
    timing = clock.timing()
    assert timing.ticks == 30 and timing.overruns == 1
    assert timing.achieved_hz == pytest.approx(100, rel=0.2)
    assert "Hz" in timing.summary()
    clock.restart()
    assert clock.wait(stop)
    stop.set()
    assert not clock.wait(stop)
    with pytest.raises(ValueError):
        TickClock(0)


def test_keys_js_is_package_data() -> None:
    src = resources.files("demo_rl.record").joinpath("web/keys.js").read_text(encoding="utf-8")
    assert "function installDemoRlKeys" in src
    script = keys_script("tok", 1234, host="127.0.0.1")
    assert script.startswith(src) and '"token": "tok"' in script
    assert not (Path(__file__).resolve().parents[2] / "web" / "keys.js").exists()  # one copy only
