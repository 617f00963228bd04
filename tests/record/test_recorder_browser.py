"""The full recording page in headless Chromium: drive with held keys, record, check the demo file.

* In-process: a :class:`Recorder` on a tiny map; one tab drives (GUI button to start recording, W, a click on
  the scene, W+D, back to W until the goal), a second tab watches (its keys are ignored). The demo file must
  validate, its actions must be the held keys step by step, the car must go forward with W and turn right with
  D. Prints the loop rate and the key → env-step latency.
* CLI: ``python -m demo_rl record`` in a subprocess on map A, started with the R shortcut, driven for a moment,
  screenshot, then Ctrl-C: exit code 0, the unfinished episode dropped (and said so), no empty file left. With
  ``DEMO_RL_UPDATE_SCREENSHOT=1`` the screenshot is copied to ``docs/record-screenshot.png``.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.record.browser import CHROMIUM, SCENE_CANVAS, launch_chromium

WAIT = 20.0  # s; for anything after the page has loaded
PAGE_WAIT = 90.0  # s; first load of the page and its key bridge (software WebGL on a loaded CI machine is slow)
REPO = Path(__file__).resolve().parents[2]
SCREENSHOT = REPO / "docs" / "record-screenshot.png"
KEYDOWN_LOG_JS = """
window.__keydowns = [];
window.addEventListener("keydown", (e) => {
  if (!e.repeat) window.__keydowns.push([e.code, performance.timeOrigin + performance.now()]);
}, true);
"""
"""Installed before viser and keys.js (whose capture listener stops propagation), so it sees every keydown."""
LOADING_LOG_JS = """
window.__loadingLog = [];
new MutationObserver(() => {
  const state = [!!document.getElementById("demo-rl-loading"), !!window.__demoRlKeys];
  const last = window.__loadingLog[window.__loadingLog.length - 1];
  if (!last || last[0] !== state[0] || last[1] !== state[1]) window.__loadingLog.push(state);
}).observe(document, {childList: true, subtree: true});
"""
"""Logs ``[notice shown, keys.js installed]`` whenever either changes."""

pytestmark = [
    pytest.mark.browser,
    pytest.mark.timeout(300),
    pytest.mark.skipif(not CHROMIUM.exists(), reason=f"browser test needs Chromium at {CHROMIUM}"),
]

playwright_sync = pytest.importorskip("playwright.sync_api", reason="browser test needs Python playwright")

from demo_rl.data import validate  # noqa: E402
from demo_rl.keymap import keys_from_state_vector, keys_to_action  # noqa: E402
from demo_rl.record.config import RecorderConfig  # noqa: E402
from demo_rl.record.recorder import Recorder  # noqa: E402


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright_sync.sync_playwright() as p:
        b = launch_chromium(p)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def new_context(browser: Any) -> Iterator[Any]:
    """``browser.new_context`` whose contexts are closed after the test, also when it fails (a tab left
    rendering would slow every later browser test)."""
    made: list[Any] = []

    def make(**kwargs: Any) -> Any:
        context = browser.new_context(**kwargs)
        context.set_default_timeout(WAIT * 1e3)
        made.append(context)
        return context

    yield make
    for context in made:
        context.close()


def open_tab(context: Any, url: str, role: str) -> Any:
    """A new tab on ``url`` whose key script has connected and been given ``role``."""
    tab = context.new_page()
    console: list[str] = []
    tab.on("console", lambda m: console.append(m.text[:160]))
    t0 = time.monotonic()
    tab.goto(url, timeout=PAGE_WAIT * 1e3)
    try:
        tab.wait_for_function(
            f"window.__demoRlKeys && window.__demoRlKeys.state().role === '{role}'", timeout=PAGE_WAIT * 1e3
        )
    except playwright_sync.TimeoutError:
        state = tab.evaluate("window.__demoRlKeys ? JSON.stringify(window.__demoRlKeys.state()) : 'no key script'")
        pytest.fail(f"no {role!r} role after {time.monotonic() - t0:.0f} s: {state}; console: {console[-8:]}")
    return tab


def click_scene(tab: Any) -> None:
    box = tab.locator(SCENE_CANVAS).bounding_box()
    assert box is not None and box["width"] > 0
    tab.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


def wait_until(predicate: Any, timeout: float = WAIT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


def recorded_steps_with(rec: Recorder, keys: set[str]) -> int:
    return sum(1 for s in rec.step_log() if s.recording and s.keys == keys)


def key_latencies_ms(keydowns: list[list[Any]], rec: Recorder) -> list[float]:
    """Keydown in the page → wall time of the first env step that applied the key."""
    log = rec.step_log()
    out = []
    for code, t_ms in keydowns:
        t = t_ms / 1e3
        first = next((s for s in log if s.wall_time >= t and code in s.keys), None)
        if first is not None:
            out.append((first.wall_time - t) * 1e3)
    return out


def test_drive_and_record_in_the_browser(new_context: Any, tmp_path: Path, bend_map_file: Path) -> None:
    out = tmp_path / "drive.h5"
    cfg = RecorderConfig(
        out=out, map=str(bend_map_file), port=0, participant="Ann <t>", max_episodes=1, time_limit_s=90, seed=5
    )
    with Recorder(cfg) as rec:
        bridge = rec.session.bridge
        context = new_context(viewport={"width": 640, "height": 400})
        context.add_init_script(KEYDOWN_LOG_JS)
        tab = open_tab(context, rec.url, "driver")
        tab.get_by_text("You drive", exact=True).wait_for()

        # A second tab watches: its controls are disabled and its keys never drive.
        small = new_context(viewport={"width": 480, "height": 320})
        watcher = open_tab(small, rec.url, "watcher")
        watcher.get_by_text("Watching", exact=True).wait_for()
        assert watcher.get_by_role("button", name="Start recording (R)").is_disabled()
        watcher_token = watcher.evaluate("window.__demoRlKeys.state().token")
        watcher.keyboard.down("KeyS")
        assert wait_until(lambda: bridge.held_keys(watcher_token) == {"KeyS"})
        time.sleep(0.2)
        assert bridge.driver_keys() == frozenset() and rec.status().speed == 0.0
        watcher.keyboard.up("KeyS")
        small.close()  # frees the CPU its software WebGL rendering takes

        tab.get_by_role("button", name="Start recording (R)").click()
        assert wait_until(lambda: rec.status().recording)
        tab.get_by_role("heading", name=re.compile("REC")).wait_for()
        kb = tab.keyboard
        kb.down("KeyW")
        assert wait_until(lambda: recorded_steps_with(rec, {"KeyW"}) >= 12)
        click_scene(tab)  # W stays held, and keys keep working after a click on the 3D view
        kb.down("KeyD")
        assert wait_until(lambda: rec.session.u.vehicle_state()["heading"] <= -0.3)
        kb.up("KeyD")
        assert rec.wait(WAIT), rec.status()  # W reaches the goal; max_episodes=1 ends the session
        kb.up("KeyW")
        keydowns = tab.evaluate("window.__keydowns")
        summary = rec.summary()
        log = [s for s in rec.step_log() if s.recording]
        context.close()

    assert rec.error is None and summary.stop_reason == "max episodes"
    demos = validate(out)
    assert demos.num_episodes == 1
    ep = demos.episodes[0]
    assert ep.success and ep.terminations[-1]
    assert ep.participant == "Ann <t>" and ep.seed is not None
    assert ep.key_states is not None
    held = [keys_from_state_vector(row) for row in ep.key_states]
    # The actions are the held keys, step by step, and exactly the steps the loop applied.
    for t, keys in enumerate(held):
        np.testing.assert_array_equal(ep.actions[t], keys_to_action(keys, "car"))
    assert [s.keys for s in log[-ep.num_steps :]] == held
    # The key sequence: (nothing,) W, W+D, W — in that order.
    phases = [k for i, k in enumerate(held) if i == 0 or held[i - 1] != k]
    assert phases[-3:] == [frozenset({"KeyW"}), frozenset({"KeyW", "KeyD"}), frozenset({"KeyW"})], phases
    x, heading, speed = (ep.infos[k] for k in ("vehicle_x", "vehicle_heading", "vehicle_speed"))
    wd_steps = np.flatnonzero([k == {"KeyW", "KeyD"} for k in held])
    first_w = held.index(frozenset({"KeyW"}))
    # Forward with W (info row t+1 is after step t): x grows, the heading stays 0.
    assert x[wd_steps[0]] - x[first_w] > 1.0 and speed[wd_steps[0]] > 1.0
    assert heading[wd_steps[0]] == pytest.approx(0.0, abs=1e-6)
    # Right with D: the heading decreased over the W+D steps.
    assert heading[wd_steps[-1] + 1] < heading[wd_steps[0]] - 0.2
    assert np.all(np.diff(heading[wd_steps[0] : wd_steps[-1] + 2]) < 1e-9)

    lat = key_latencies_ms(keydowns, rec)
    timing = summary.timing
    print(
        f"\n{timing.summary()}\nkey latency (page keydown -> first env step applying it): "
        f"{', '.join(f'{v:.1f}' for v in lat)} ms"
    )
    # Keys act within a few 50 ms ticks, and the loop keeps to real time (bounds loose enough for a loaded CI
    # machine; the rates themselves are what the print above reports).
    assert len(lat) >= 2 and max(lat) < 500.0
    assert 14.0 < timing.achieved_hz < 22.0


EARLY_KEYS_JS = """
window.__earlyKeyTimer = setInterval(() => {
  if (!document.body) return;
  if (window.__demoRlKeys && window.__demoRlKeys.state().connected) { clearInterval(window.__earlyKeyTimer); return; }
  window.dispatchEvent(new KeyboardEvent("keydown", {code: "KeyW", key: "w", bubbles: true}));
  window.dispatchEvent(new KeyboardEvent("keyup", {code: "KeyW", key: "w", bubbles: true}));
}, 50);
"""
"""Taps W every 50 ms until the key script's connection is open: the keys a person presses too early."""


def test_a_key_pressed_before_the_keys_are_live_gets_a_sign(new_context: Any, tmp_path: Path) -> None:
    """While the maze loads or the key script connects, a key press is not lost without a sign: the loading
    notice or the badge says the keys are not live yet; the notice goes soon after the key script arrives."""
    cfg = RecorderConfig(out=tmp_path / "early.h5", map="C", port=0, time_limit_s=120, seed=1)
    with Recorder(cfg) as rec:
        context = new_context(viewport={"width": 800, "height": 500})
        context.add_init_script(EARLY_KEYS_JS)
        tab = open_tab(context, rec.url, "driver")
        early = tab.evaluate("(window.__demoRlLoading ? window.__demoRlLoading.earlyKeys : 0)")
        missed = tab.evaluate("window.__demoRlKeys.state().missed")
        assert early + missed > 0, (early, missed)  # counted, and shown (notice line or badge text)
        tab.wait_for_function("window.__demoRlLoading && window.__demoRlLoading.removedAt !== null")
        assert tab.locator("#demo-rl-keys-badge").text_content() == "keys: driving"  # live now, and says so


def test_keys_keep_and_discard_episodes_and_the_page_says_so(new_context: Any, tmp_path: Path) -> None:
    """R starts, E ends & keeps, X discards, the stop button keeps: each shown in the HUD; the file has the two."""
    out = tmp_path / "keep.h5"
    events: list[str] = []
    cfg = RecorderConfig(out=out, map="A", port=0, time_limit_s=120, seed=4)
    with Recorder(cfg, on_event=events.append) as rec:
        context = new_context(viewport={"width": 1024, "height": 640})
        context.add_init_script(LOADING_LOG_JS)
        tab = open_tab(context, rec.url, "driver")
        # The "Loading the maze…" notice showed before the scene (and keys.js, sent after it), and went after.
        tab.wait_for_function("window.__demoRlLoading && window.__demoRlLoading.removedAt !== null")
        tab.wait_for_function("!document.getElementById('demo-rl-loading')")
        log = [tuple(x) for x in tab.evaluate("window.__loadingLog")]
        assert log[0] == (False, False) and log[-1] == (False, True), log
        # The notice was up by the time keys.js arrived (on a busy machine both can land in one mutation batch).
        first_keys = next(i for i, (_, keys) in enumerate(log) if keys)
        assert any(shown for shown, _ in log[: first_keys + 1]), log
        badge = tab.locator("#demo-rl-keys-badge").bounding_box()
        assert badge is not None and badge["x"] >= 64  # right of viser's axis gizmo (bottom left)
        click_scene(tab)
        kb = tab.keyboard

        def drive(steps: int) -> None:
            before = recorded_steps_with(rec, {"KeyW"})
            kb.down("KeyW")
            assert wait_until(lambda: recorded_steps_with(rec, {"KeyW"}) >= before + steps)
            kb.up("KeyW")

        kb.press("KeyR")
        tab.get_by_role("heading", name=re.compile("REC")).wait_for()
        drive(8)
        first_seed = rec.status().episode_seed
        kb.press("KeyE")  # end & keep: saved as not finished, the next episode starts, still recording
        tab.get_by_text(re.compile("ended by the driver, kept as not finished")).wait_for()
        assert rec.status().recording and rec.status().saved_session == 1
        assert rec.status().episode_seed != first_seed
        drive(4)
        kb.press("KeyX")  # discard: the page says what was dropped
        tab.get_by_text(re.compile(r"discarded the episode in progress \(\d+\.\d s, \d+ steps, not saved\)")).wait_for()
        drive(5)
        stop = tab.get_by_role("button", name="Stop recording, keep episode (R)")
        color = stop.evaluate("b => getComputedStyle(b).backgroundColor")
        r, _g, b = (int(v) for v in re.findall(r"\d+", color)[:3])
        assert r > 200 and r - b > 100, color  # orange: clearly active, not viser's grey
        stop.click()
        tab.get_by_text(re.compile("recording stopped, kept as not finished")).wait_for()
        tab.get_by_role("heading", name=re.compile("Not recording")).wait_for()
        assert rec.status().saved_session == 2
        rec.stop()
        assert rec.wait(WAIT)
        context.close()

    assert rec.error is None
    demos = validate(out)
    assert demos.num_episodes == 2 and len(events) == 3, events
    for ep in demos.episodes:
        assert not ep.success and ep.truncations[-1] and not ep.terminations.any()
        assert ep.key_states is not None and ep.key_states[:, 0].sum() >= 4  # W held
    assert demos.episodes[0].seed == first_seed


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_cli_record_drive_screenshot_and_ctrl_c(new_context: Any, tmp_path: Path) -> None:
    out = tmp_path / "cli.h5"
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "demo_rl", "record", "--map", "A", "--out", str(out), "--port", str(port),
         "--participant", "cli", "--seed", "2", "--time-limit", "60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )  # fmt: skip
    try:
        assert proc.stdout is not None and proc.stderr is not None
        lines = []
        match = None
        while match is None:
            line = proc.stdout.readline()
            assert line, "".join(lines) + proc.stderr.read()  # the process ended without printing the URL
            lines.append(line)
            match = re.search(r"recording page: (http://\S+)", line)
        assert match.group(1) == f"http://127.0.0.1:{port}"
        context = new_context(viewport={"width": 1280, "height": 720})
        tab = open_tab(context, match.group(1), "driver")
        click_scene(tab)
        tab.keyboard.press("KeyR")  # the shortcut starts the recording
        tab.get_by_role("heading", name=re.compile("REC")).wait_for()
        with_close = tab.locator(".mantine-Notification-closeButton")
        if with_close.count():
            with_close.first.click()  # the "software WebGL" notice of headless Chromium
        kb = tab.keyboard
        kb.down("KeyW")  # drive along the first lane of map A, then coast (the page lags on a busy machine)
        # Any checkpoint count above 0: on a lagging page the HUD may skip "1 / 45".
        tab.get_by_role("cell", name=re.compile(r"^[1-9][0-9]* [/] 45$")).first.wait_for()
        kb.up("KeyW")
        shot = tmp_path / "record.png"
        tab.screenshot(path=str(shot))
        assert shot.stat().st_size > 10_000
        if os.environ.get("DEMO_RL_UPDATE_SCREENSHOT") == "1":
            SCREENSHOT.parent.mkdir(exist_ok=True)
            shutil.copyfile(shot, SCREENSHOT)
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        stdout, stderr = proc.communicate(timeout=WAIT)
        context.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert "stopped: wrote 0 episodes" in stdout
    assert "dropped the unfinished episode in progress" in stdout  # Ctrl-C says what it threw away
    assert "loop " in stdout and " Hz" in stdout
    assert not out.exists()  # the unfinished episode was dropped, so the new file was not kept
