"""The recording page under hostile input: real websocket clients against a running recorder.

Any web page open in the same browser can open websockets to 127.0.0.1, so these tests play such pages:

* the key bridge refuses a foreign, missing or malformed ``Origin`` (HTTP 403), a missing or wrong token
  (4001), and closes only the offending connection on an oversized (1009) or malformed (4004) frame; each
  refusal is counted and logged once with its reason, and nothing of it reaches the env or the file;
* viser's own websocket: a client from a foreign origin is closed (1008) before viser handles any of its
  messages, so it gets no panel and no token; a client from the page's origin that never proved its token over
  the bridge cannot press the recorder's buttons;
* a second client floods the bridge at 1,000 messages/s (from its own process) while the driver records: the
  loop keeps 20 Hz (the recorder's own tick clock), the episodes written are identical to a run without the
  flood, and the servers are still up afterwards.

The long flood (``-m slow``) prints the figures quoted in docs/reliability.md::

    python -m pytest -m slow tests/record/test_hostile.py -s
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus

from demo_rl.data import DemoFile, validate
from demo_rl.keymap import KEY_NAMES
from demo_rl.record import commands as cmd
from demo_rl.record.commands import Command
from demo_rl.record.keybridge import (
    CLOSE_MALFORMED,
    CLOSE_UNKNOWN_TOKEN,
    BridgeStats,
    KeyBridge,
    origin_refusal,
)
from demo_rl.record.keyproto import normalize_origin, page_origins
from demo_rl.record.page import CLOSE_POLICY
from demo_rl.record.recorder import Recorder
from demo_rl.record.timing import LoopTiming
from tests.record.hostile import ViserClient
from tests.record.test_keybridge import FakePage, open_ws
from tests.record.test_recorder import config, wait_until

REPO = Path(__file__).resolve().parents[2]
WAIT = 10.0  # s
FOREIGN = "http://evil.example"
STRAIGHT_MAP: dict[str, Any] = {
    "name": "straight",
    "size": [60, 20],
    "start": {"x": 5, "y": 10, "heading": 0},
    "goal": {"x": 40, "y": 10},
    "goal_radius": 4,
    "obstacles": [],
}
"""Holding W alone reaches the goal in 62 steps (3.1 s): every episode is the same, whatever the timing."""
FLOOD_RATE = 1000.0  # messages per second


@pytest.fixture
def straight_map_file(tmp_path: Path) -> Path:
    path = tmp_path / "straight.json"
    path.write_text(json.dumps(STRAIGHT_MAP), encoding="utf-8")
    return path


@pytest.fixture
def recorder(tmp_path: Path, straight_map_file: Path) -> Iterator[Recorder]:
    with Recorder(config(tmp_path / "demos.h5", map=str(straight_map_file))) as rec:
        yield rec


def page_origin(rec: Recorder) -> str:
    return f"http://127.0.0.1:{rec.port}"


def refusals(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if "refused" in r.getMessage() or "closed viser" in r.getMessage()]


# ------------------------------------------------------------------------------------------------ origins
def test_origins_of_the_page() -> None:
    assert normalize_origin("HTTP://LocalHost:8080/") == "http://localhost:8080"
    assert normalize_origin("http://127.0.0.1:80") == "http://127.0.0.1"
    assert normalize_origin("https://[::1]:443") == "https://[::1]"
    for bad in ("null", "file://", "http://a/b", "ftp://x", "http://u@x", "http://x:99999", ""):
        with pytest.raises(ValueError, match="not an origin"):
            normalize_origin(bad)
    loopback = ("http://127.0.0.1:8080", "http://[::1]:8080", "http://localhost:8080")
    assert page_origins("127.0.0.1", 8080) == loopback
    assert page_origins("0.0.0.0", 8080, ["http://192.168.1.5:8080"]) == (*loopback, "http://192.168.1.5:8080")
    assert page_origins("myhost", 9000) == ("http://myhost:9000",)
    allowed = page_origins("127.0.0.1", 8080)
    assert origin_refusal("http://localhost:8080", allowed) is None
    assert origin_refusal("http://127.0.0.1:8081", allowed) == "foreign origin"
    assert origin_refusal("http://127.0.0.1.evil.example:8080", allowed) == "foreign origin"
    assert origin_refusal("null", allowed) == "malformed origin"
    assert origin_refusal(None, allowed) == "missing origin"
    assert origin_refusal(None, allowed, allow_missing=True) is None


# ------------------------------------------------------------------------------------------- the key bridge
def assert_refused_handshake(bridge: KeyBridge, origin: str | None) -> None:
    with pytest.raises(InvalidStatus) as info:
        open_ws(bridge, origin)
    assert info.value.response.status_code == 403


def assert_closed_with(ws: Any, code: int) -> None:
    with pytest.raises(ConnectionClosed) as info:
        while True:
            ws.recv(timeout=WAIT)
    assert info.value.rcvd is not None and info.value.rcvd.code == code


def test_bridge_refuses_foreign_origins_bad_tokens_and_bad_frames(
    recorder: Recorder, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING)
    rec = recorder
    bridge = rec.session.bridge
    own = page_origin(rec)
    assert own in bridge.config.allowed_origins
    driver = FakePage(bridge, bridge.new_token("driver"), heartbeat_s=0.1)
    assert wait_until(lambda: bridge.driver == driver.token)
    driver.send("keys", ["KeyW"])
    assert wait_until(lambda: rec.status().episode_steps >= 5)

    hello = {"type": "keys", "keys": ["KeyS"], "seq": 1, "t": time.time() * 1e3}
    # Handshakes from other pages, and without an Origin (not a browser): refused before any frame.
    assert_refused_handshake(bridge, FOREIGN)
    assert_refused_handshake(bridge, f"http://127.0.0.1:{rec.port + 1}")  # another local page
    assert_refused_handshake(bridge, None)
    assert_refused_handshake(bridge, "null")
    # The page's origin, but no token or a wrong one.
    with open_ws(bridge, own) as ws:
        ws.send(json.dumps(hello))
        assert_closed_with(ws, CLOSE_UNKNOWN_TOKEN)
    with open_ws(bridge, own) as ws:
        ws.send(json.dumps({**hello, "token": "x" * 22}))
        assert_closed_with(ws, CLOSE_UNKNOWN_TOKEN)
    with open_ws(bridge, own) as ws:  # a guess of the driver's token with one character changed
        ws.send(json.dumps({**hello, "token": driver.token[:-1] + ("A" if driver.token[-1] != "A" else "B")}))
        assert_closed_with(ws, CLOSE_UNKNOWN_TOKEN)
    # A registered tab that sends an oversized or a malformed frame loses only its own connection.
    limit = bridge.config.max_message_bytes
    with open_ws(bridge, own) as ws:
        ws.send("{" + " " * limit + "}")  # before its hello
        assert_closed_with(ws, 1009)
    tab = bridge.new_token("second tab")
    with open_ws(bridge, own) as ws:
        ws.send(json.dumps({**hello, "token": tab}))
        assert json.loads(ws.recv(timeout=WAIT)) == {"type": "role", "role": "watcher"}
        ws.send(json.dumps({**hello, "token": tab, "seq": 2, "pad": "x" * limit}))
        assert_closed_with(ws, 1009)
    with open_ws(bridge, own) as ws:
        ws.send(json.dumps({**hello, "token": tab}))
        assert json.loads(ws.recv(timeout=WAIT))["role"] == "watcher"
        ws.send('{"type": "keys", "token": ')
        assert_closed_with(ws, CLOSE_MALFORMED)

    # The driver was never disturbed: every step since it pressed W applied W alone.
    time.sleep(0.3)
    log = rec.step_log()
    assert log and all(s.keys == {"KeyW"} for s in log)
    assert bridge.driver == driver.token
    assert rec.status().recording is False
    stats = bridge.stats()
    assert stats.refused == {
        "foreign origin": 2,
        "missing origin": 1,
        "malformed origin": 1,
        "missing token": 1,
        "unknown token": 2,
        "frame too large": 2,
        "malformed frame": 1,
    }
    assert stats.connections == 3  # the driver and the second tab's two connections
    lines = refusals(caplog)
    assert len(lines) == stats.refused_total  # once per connection
    assert sum("foreign origin" in line and FOREIGN in line for line in lines) == 1
    assert not any(driver.token in line or tab in line for line in lines)  # tokens are never logged
    driver.close()


# ------------------------------------------------------------------------------------- viser's websocket
def test_viser_refuses_foreign_pages_and_ignores_unproven_tabs(
    recorder: Recorder, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING)
    rec = recorder
    bridge, page = rec.session.bridge, rec.session.page
    tokens_before = {c.token for c in bridge.clients()}

    # A foreign page (and a client without an Origin) is closed before viser sends or handles anything.
    for origin in (FOREIGN, None):
        foreign = ViserClient(rec.port, origin)
        foreign.pump(lambda: False, timeout=2.0)
        assert foreign.close_code == CLOSE_POLICY
        assert foreign.messages == [] and foreign.token is None and not foreign.buttons
        foreign.close()
    assert page.refused() == 2
    assert {c.token for c in bridge.clients()} == tokens_before  # no token was issued
    assert sum("closed viser client" in line for line in refusals(caplog)) == 2

    # A viser client of the page's own origin gets a panel and a token, but until its page connects to the
    # bridge with that token (which only a page of an allowed origin can) its buttons are ignored.
    tab = ViserClient(rec.port, f"http://localhost:{rec.port}")
    assert tab.pump(lambda: tab.token is not None and "Start recording (R)" in tab.buttons, timeout=WAIT)
    assert tab.token is not None and not bridge.proven(tab.token)
    tab.click("Start recording (R)")
    assert wait_until(lambda: rec.session.ignored_commands >= 1)
    time.sleep(0.3)
    assert rec.status().recording is False
    assert sum("ignored toggle_recording" in r.getMessage() for r in caplog.records) == 1

    with open_ws(bridge, page_origin(rec)) as ws:
        ws.send(json.dumps({"type": "keys", "token": tab.token, "keys": [], "seq": 1}))
        assert json.loads(ws.recv(timeout=WAIT))["type"] == "role"
        assert bridge.proven(tab.token)
        tab.click("Start recording (R)")
        assert wait_until(lambda: rec.status().recording)
    tab.close()


# ------------------------------------------------------------------------------------------------ floods
@dataclasses.dataclass
class Run:
    """One recording session of ``episodes`` straight episodes, with or without a flood."""

    demos: DemoFile
    timing: LoopTiming
    """The loop over the recording (from the start of recording to the last episode)."""
    stats: BridgeStats
    flood: dict[str, Any] | None = None
    """The flooder's report (sent, seconds, rate)."""
    flooder_applied: int = 0
    flooder_dropped: int = 0
    connect_flood: dict[str, Any] | None = None


def start_flooder(*args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.record.hostile", "flood", *args],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.strip() == "ready", f"flooder did not start: {line!r} {proc.stderr.read() if proc.stderr else ''}"
    return proc


def stop_flooder(proc: subprocess.Popen[str]) -> dict[str, Any]:
    proc.send_signal(2)  # SIGINT: report and exit
    out, err = proc.communicate(timeout=WAIT)
    assert proc.returncode == 0, err
    report: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    return report


def assert_servers_up(rec: Recorder) -> None:
    """A fresh page is heard by the bridge, and viser still serves the page."""
    bridge = rec.session.bridge
    late = FakePage(bridge, bridge.new_token("late tab"), heartbeat_s=0.1)
    late.send("keys", ["KeyA"])
    assert bridge.wait_until(lambda: bridge.held_keys(late.token) == {"KeyA"}, WAIT)
    late.close()
    with urllib.request.urlopen(f"http://127.0.0.1:{rec.port}/", timeout=WAIT) as response:
        assert response.status == 200


def record(out: Path, map_file: Path, episodes: int, *, flood: bool, connect_rate: float = 0.0) -> Run:
    """Record ``episodes`` episodes holding W; with ``flood``, while a second tab sends 1,000 messages/s."""
    with Recorder(config(out, map=str(map_file), max_episodes=episodes, seed=11, time_limit_s=600.0)) as rec:
        bridge = rec.session.bridge
        url = f"ws://127.0.0.1:{bridge.port}"
        driver = FakePage(bridge, bridge.new_token("driver"), heartbeat_s=0.1)
        assert wait_until(lambda: bridge.driver == driver.token)
        flooder = connector = None
        flooder_token = bridge.new_token("flooding tab")
        if flood:
            flooder = start_flooder(
                url, "--origin", page_origin(rec), f"--token={flooder_token}", "--rate", str(FLOOD_RATE)
            )
            assert wait_until(lambda: bridge.role(flooder_token) == "watcher")
        if connect_rate:
            connector = start_flooder(url, "--mode", "connect", "--origin", FOREIGN, "--rate", str(connect_rate))
        if flood or connect_rate:
            time.sleep(1.0)  # the floods run at full rate before the recording starts
        driver.send("keys", ["KeyW"])
        assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyW"}, WAIT)
        since = rec.session.clock.now()
        rec.submit(Command(cmd.START_RECORDING))  # restarts the episode from its reset, W held
        assert rec.wait(episodes * 3.1 + 30.0), rec.status()
        timing = rec.timing(since)
        report = stop_flooder(flooder) if flooder is not None else None
        connect_report = stop_flooder(connector) if connector is not None else None
        info = {c.token: c for c in bridge.clients()}.get(flooder_token)
        assert_servers_up(rec)
        stats = bridge.stats()
        driver.close()
        assert rec.error is None
        assert rec.summary().stop_reason == "max episodes"
    return Run(
        validate(out),
        timing,
        stats,
        report,
        info.messages if info is not None else 0,
        info.dropped if info is not None else 0,
        connect_report,
    )


def assert_same_episodes(a: DemoFile, b: DemoFile) -> None:
    assert a.num_episodes == b.num_episodes
    for x, y in zip(a.episodes, b.episodes, strict=True):
        assert (x.success, x.time_s, x.seed, x.num_steps) == (y.success, y.time_s, y.seed, y.num_steps)
        for name in ("observations", "actions", "rewards", "terminations", "truncations", "key_states"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=name)
        for key in set(x.infos) - {"wall_time_s"}:
            np.testing.assert_array_equal(x.infos[key], y.infos[key], err_msg=key)


def check_flood(tmp_path: Path, map_file: Path, episodes: int, connect_rate: float = 0.0) -> tuple[Run, Run]:
    quiet = record(tmp_path / "quiet.h5", map_file, episodes, flood=False)
    flooded = record(tmp_path / "flooded.h5", map_file, episodes, flood=True, connect_rate=connect_rate)
    # The recording is what the driver held, and identical with and without the flood.
    assert quiet.demos.num_episodes == episodes
    only_w = np.zeros(len(KEY_NAMES), dtype=np.uint8)
    only_w[KEY_NAMES.index("KeyW")] = 1
    for ep in quiet.demos.episodes:
        assert ep.success and ep.key_states is not None
        np.testing.assert_array_equal(ep.key_states, np.tile(only_w, (ep.num_steps, 1)))
    assert_same_episodes(quiet.demos, flooded.demos)
    # The flood ran at its rate for the whole recording, and the bridge dropped all but its rate limit.
    assert flooded.flood is not None
    assert flooded.flood["closed"] is None  # never disconnected: it only loses its excess
    assert flooded.flood["rate"] >= 0.9 * FLOOD_RATE
    assert flooded.flood["sent"] >= 0.9 * FLOOD_RATE * (flooded.timing.ticks / 20.0)
    limit = 100.0 * flooded.flood["seconds"] + 50 + 2  # max_messages_per_s * time + burst (+ hello, rounding)
    assert flooded.flooder_applied <= limit
    assert flooded.flooder_applied + flooded.flooder_dropped >= 0.99 * flooded.flood["sent"]
    # The loop kept its 20 Hz.
    for run in (quiet, flooded):
        assert run.timing.achieved_hz >= 19.0, run.timing.summary()
    assert flooded.timing.achieved_hz >= quiet.timing.achieved_hz - 0.5
    return quiet, flooded


def describe(quiet: Run, flooded: Run) -> str:
    f = flooded.flood or {}
    lines = [
        f"flood: {f.get('sent')} messages in {f.get('seconds', 0):.1f} s ({f.get('rate', 0):.0f}/s) from a second tab;"
        f" the bridge applied {flooded.flooder_applied} and dropped {flooded.flooder_dropped} unread",
        f"loop without flood: {quiet.timing.summary()}",
        f"loop with flood:    {flooded.timing.summary()}",
        f"episodes: {flooded.demos.num_episodes} x {flooded.demos.episodes[0].num_steps} steps, identical with and"
        " without the flood",
        f"bridge with flood: {flooded.stats}",
    ]
    if flooded.connect_flood is not None:
        c = flooded.connect_flood
        lines.append(
            f"foreign-origin handshakes: {c['sent']} in {c['seconds']:.1f} s ({c['rate']:.0f}/s), "
            f"answers {c['statuses']}"
        )
    return "\n".join(lines)


def test_flood_from_a_second_tab_changes_nothing(tmp_path: Path, straight_map_file: Path) -> None:
    quiet, flooded = check_flood(tmp_path, straight_map_file, episodes=1)
    print("\n" + describe(quiet, flooded))


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_long_flood_changes_nothing(tmp_path: Path, straight_map_file: Path) -> None:
    quiet, flooded = check_flood(tmp_path, straight_map_file, episodes=10, connect_rate=50.0)
    assert flooded.connect_flood is not None
    assert set(flooded.connect_flood["statuses"]) == {"403"}
    assert flooded.stats.refused.get("foreign origin", 0) == flooded.connect_flood["sent"]
    print("\n" + describe(quiet, flooded))
