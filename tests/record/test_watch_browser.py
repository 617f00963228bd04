"""``watch`` and ``record --assist`` in headless Chromium.

* watch: ``models/car.zip`` drives map A beside a heuristic ghost; the HUD's position changes, the speed
  dropdown makes the episode's time run 4× faster, Space pauses, the ghost checkbox hides the ghost; a second
  tab watches without controls. Prints the loop rate while the agent drives. With
  ``DEMO_RL_UPDATE_SCREENSHOT=1`` a screenshot goes to ``docs/watch-screenshot.png``.
* record --assist: the agent drives; holding S mid-episode gives the person the wheel for exactly the held
  steps plus the 1 s hand-back wait, the applied actions are the keys' meanwhile, the agent's proposals are
  stored throughout, and the file validates. Prints the key-to-takeover latency.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from demo_rl.envs.config import CONTROL_DT
from tests.record.browser import CHROMIUM, launch_chromium
from tests.record.test_recorder_browser import KEYDOWN_LOG_JS, PAGE_WAIT, WAIT, click_scene, open_tab, wait_until
from tests.record.test_watch_assist import CAR_MODEL, check_interventions

REPO = Path(__file__).resolve().parents[2]
SCREENSHOT = REPO / "docs" / "watch-screenshot.png"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.timeout(300),
    pytest.mark.skipif(not CHROMIUM.exists(), reason=f"browser test needs Chromium at {CHROMIUM}"),
]

playwright_sync = pytest.importorskip("playwright.sync_api", reason="browser test needs Python playwright")

from demo_rl.data import validate  # noqa: E402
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
    made: list[Any] = []

    def make(**kwargs: Any) -> Any:
        context = browser.new_context(**kwargs)
        context.set_default_timeout(WAIT * 1e3)
        made.append(context)
        return context

    yield make
    for context in made:
        context.close()


def hud_value(tab: Any, row: str) -> str:
    """The text of the HUD table's cell right of ``row``."""
    cell = tab.locator("td", has_text=re.compile(f"^{re.escape(row)}$")).first
    return str(cell.locator("xpath=following-sibling::td[1]").inner_text())


def hud_time(tab: Any) -> float:
    return float(hud_value(tab, "Time").split()[0])


def choose(tab: Any, label: str, option: str) -> None:
    """Pick ``option`` in the viser dropdown ``label``."""
    target = tab.locator("label", has_text=re.compile(f"^{re.escape(label)}$")).first.get_attribute("for")
    tab.locator(f"[id='{target}']").click()
    tab.get_by_role("option", name=option, exact=True).click()


def test_watch_an_agent_with_a_ghost(new_context: Any) -> None:
    cfg = RecorderConfig(out=None, agent=str(CAR_MODEL), ghost="heuristic", map="A", port=0, seed=1, time_limit_s=200)
    with Recorder(cfg) as rec:
        context = new_context(viewport={"width": 1280, "height": 720})
        tab = open_tab(context, rec.url, "driver")
        tab.get_by_role("heading", name=re.compile("Watching car drive")).wait_for()
        first = hud_value(tab, "Position")
        assert wait_until(lambda: hud_value(tab, "Position") != first)  # the agent moves, the HUD says so
        assert wait_until(lambda: hud_value(tab, "Heuristic here").endswith(" s"), timeout=60)
        assert re.match(r"heuristic, \d+ m (ahead|behind)", hud_value(tab, "Ghost"))
        assert re.search(r"[■]", hud_value(tab, "Throttle") + hud_value(tab, "Steering"))  # the action bars

        # A second tab watches: its controls are disabled.
        other = new_context(viewport={"width": 640, "height": 400})
        watcher = open_tab(other, rec.url, "watcher")
        assert watcher.get_by_role("button", name="Pause (space)").is_disabled()
        other.close()

        # Speed 4×: the episode's time runs about four times faster than the wall clock.
        tab.get_by_role("button", name="Restart episode (X)").click()  # 30 s of episode ahead, 7.5 s at 4×
        assert wait_until(lambda: rec.status().time_s < 2.0)
        choose(tab, "Speed", "4×")
        assert wait_until(lambda: rec.session.speed == 4.0)
        # Four env steps per loop tick: measured against the ticks the loop achieved, so that a machine too busy to
        # keep 20 Hz (a loaded CI runner) still checks the setting and not the machine's speed.
        t0, w0, c0 = hud_time(tab), time.monotonic(), rec.session.clock.now()
        time.sleep(2.5)
        t1, w1 = hud_time(tab), time.monotonic()
        hz = rec.timing(since=c0).achieved_hz
        assert t1 > t0 and (t1 - t0) / ((w1 - w0) * hz * CONTROL_DT) == pytest.approx(4.0, rel=0.3), (t0, t1, hz)
        choose(tab, "Speed", "1×")
        assert wait_until(lambda: rec.session.speed == 1.0)

        # Space pauses and resumes.
        click_scene(tab)
        tab.keyboard.press("Space")
        tab.get_by_role("heading", name=re.compile("Paused")).wait_for()
        steps = rec.status().episode_steps
        time.sleep(0.5)
        assert rec.status().episode_steps == steps
        tab.keyboard.press("Space")
        tab.get_by_role("heading", name=re.compile("Watching car drive")).wait_for()

        # The ghost: shown in lockstep, hidden by its checkbox.
        ghost = rec.session.ghost
        assert ghost is not None and ghost.visible
        # in lockstep until the ghost (the faster heuristic) reaches the goal and waits there
        assert ghost.done or abs(ghost.u._steps - rec.session.u._steps) <= 1
        tab.wait_for_function("!document.getElementById('demo-rl-loading')", timeout=PAGE_WAIT * 1e3)
        assert wait_until(lambda: rec.status().time_s >= 16.0, timeout=60)  # the ghost pulls ahead on A
        notice = tab.locator(".mantine-Notification-closeButton")
        if notice.count():
            notice.first.click()  # the "software WebGL" notice of headless Chromium
        time.sleep(0.5)
        shot = Path(os.environ.get("PYTEST_TMP", "/tmp")) / f"watch-{os.getpid()}.png"
        tab.screenshot(path=str(shot))
        assert shot.stat().st_size > 10_000
        if os.environ.get("DEMO_RL_UPDATE_SCREENSHOT") == "1":
            shutil.copyfile(shot, SCREENSHOT)
        tab.get_by_role("checkbox", name="Show the ghost").uncheck()
        assert wait_until(lambda: not ghost.visible)
        timing = rec.timing()
        rec.stop()
        assert rec.wait(WAIT)
        context.close()
    assert rec.error is None
    print(f"\nwatch (models/car.zip + heuristic ghost, headless Chromium): {timing.summary()}")
    assert 17.0 < timing.achieved_hz < 21.0


def test_assist_take_the_wheel_and_hand_it_back(new_context: Any, tmp_path: Path) -> None:
    out = tmp_path / "assist.h5"
    cfg = RecorderConfig(
        out=out, agent=str(CAR_MODEL), map="A", port=0, seed=3, time_limit_s=200, start_recording=True,
        participant="tester",
    )  # fmt: skip
    with Recorder(cfg) as rec:
        context = new_context(viewport={"width": 1024, "height": 640})
        context.add_init_script(KEYDOWN_LOG_JS)
        tab = open_tab(context, rec.url, "driver")
        click_scene(tab)
        tab.get_by_role("heading", name=re.compile("REC")).wait_for()
        assert wait_until(lambda: rec.status().episode_steps >= 40)  # the agent drives
        assert rec.status().agent.driver == "agent"  # type: ignore[union-attr]
        kb = tab.keyboard

        def take_over(code: str, steps: int) -> None:
            before = rec.status().episode_steps
            kb.down(code)
            assert wait_until(lambda: rec.status().agent.driver == "you")  # type: ignore[union-attr]
            assert wait_until(lambda: rec.status().episode_steps >= before + steps)
            kb.up(code)

        take_over("KeyS", 15)  # brake; released: the agent takes back after 1 s
        tab.get_by_text(re.compile("the agent takes back in")).first.wait_for()
        assert wait_until(lambda: rec.status().agent.driver == "agent")  # type: ignore[union-attr]
        back = rec.status().episode_steps
        assert wait_until(lambda: rec.status().episode_steps >= back + 10)
        take_over("KeyD", 8)  # steer right, then T hands back at once
        kb.press("KeyT")
        assert wait_until(lambda: rec.status().agent.driver == "agent")  # type: ignore[union-attr]
        back = rec.status().episode_steps
        assert wait_until(lambda: rec.status().episode_steps >= back + 10)
        take_over("ArrowUp", 6)
        assert wait_until(lambda: rec.status().agent.driver == "agent")  # type: ignore[union-attr]
        back = rec.status().episode_steps
        assert wait_until(lambda: rec.status().episode_steps >= back + 5)
        kb.press("KeyE")  # end & keep
        assert wait_until(lambda: rec.status().saved_session == 1)
        keydowns = tab.evaluate("window.__keydowns")
        log = [s for s in rec.step_log() if s.recording]
        timing = rec.timing()
        rec.stop()
        assert rec.wait(WAIT)
        context.close()
    assert rec.error is None
    demos = validate(out)
    assert demos.num_episodes == 1 and demos.metadata.assisted
    ep = demos.episodes[0]
    log = log[-ep.num_steps :]
    # T took effect at the first step after its press; every intervention there ended at once
    t_press = next(t / 1e3 for code, t in keydowns if code == "KeyT")
    t_step = next(s.episode_step for s in log if s.wall_time >= t_press)
    check_interventions(ep, handback_steps=20, hand_backs=frozenset({t_step}))
    assert ep.interventions is not None and not ep.interventions[t_step] and ep.interventions[t_step - 1]
    assert len(np.flatnonzero(np.diff(ep.interventions.astype(int)) == 1)) == 3  # three takeovers
    # key press in the page -> the first step the person drove (intervention 1)
    latencies = []
    for code, t_ms in keydowns:
        if code in ("KeyS", "KeyD", "ArrowUp"):
            first = next(s for s in log if s.intervention and s.wall_time >= t_ms / 1e3)
            latencies.append((first.wall_time - t_ms / 1e3) * 1e3)
    print(
        f"\nassist (models/car.zip): key press -> takeover {', '.join(f'{v:.1f}' for v in latencies)} ms; "
        f"{timing.summary()}"
    )
    assert len(latencies) == 3 and max(latencies) < 500.0
