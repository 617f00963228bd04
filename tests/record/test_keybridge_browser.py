"""The key-capture script in a real viser page, driven by headless Chromium.

Guards the private viser API the recording page depends on (``RunJavascriptMessage``, viser 1.1.1) and the
claims of ``keys.js``: held sets reach the bridge, also after a click on the 3D canvas; viser's camera
never sees the driving keys; blur releases keys; a second tab only watches; and it prints the latency.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from tests.record.browser import CHROMIUM, SCENE_CANVAS, launch_chromium

WAIT = 15.0  # s; a key or role change reaching the other side
PAGE_WAIT = 90.0  # s; first load of the page and its key bridge (software WebGL on a loaded CI machine is slow)
HIDE_TAB_JS = """
Object.defineProperty(document, "visibilityState", {value: "hidden", configurable: true});
document.dispatchEvent(new Event("visibilitychange"));
"""

pytestmark = [
    pytest.mark.browser,
    pytest.mark.timeout(300),
    pytest.mark.skipif(not CHROMIUM.exists(), reason=f"browser test needs Chromium at {CHROMIUM}"),
]

playwright_sync = pytest.importorskip("playwright.sync_api", reason="browser test needs Python playwright")
viser = pytest.importorskip("viser")

from demo_rl.record.keybridge import KeyBridge, KeyBridgeConfig  # noqa: E402
from demo_rl.record.keyproto import page_origins  # noqa: E402
from demo_rl.record.page import KeyCapturePage, keys_script, run_javascript  # noqa: E402


@pytest.fixture
def app() -> Iterator[tuple[Any, KeyBridge, KeyCapturePage]]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    server.scene.add_grid("/grid", width=10.0, height=10.0)
    server.gui.add_text("Name", initial_value="")
    with KeyBridge(KeyBridgeConfig(allowed_origins=page_origins("127.0.0.1", server.get_port()))) as bridge:
        page = KeyCapturePage(server, bridge)
        try:
            yield server, bridge, page
        finally:
            page.close()
            server.stop()


@pytest.fixture
def browser() -> Iterator[Any]:
    with playwright_sync.sync_playwright() as p:
        b = launch_chromium(p)
        try:
            yield b
        finally:
            b.close()


def open_tab(context: Any, url: str, role: str) -> tuple[Any, str]:
    tab = context.new_page()
    tab.goto(url, timeout=PAGE_WAIT * 1e3)
    tab.wait_for_function(
        f"window.__demoRlKeys && window.__demoRlKeys.state().role === '{role}'", timeout=PAGE_WAIT * 1e3
    )
    token = tab.evaluate("window.__demoRlKeys.state().token")
    return tab, token


def click_scene(tab: Any) -> None:
    """Click the middle of viser's three.js canvas (a plain click, no drag)."""
    box = tab.locator(SCENE_CANVAS).bounding_box()
    assert box is not None and box["width"] > 0
    tab.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


def camera_position(client: Any) -> np.ndarray:
    deadline = time.monotonic() + PAGE_WAIT
    while True:
        try:
            return np.array(client.camera.position, dtype=float)
        except AssertionError:  # viser asserts until the first camera message arrived
            if time.monotonic() > deadline:
                raise
            time.sleep(0.02)


def test_keys_reach_bridge_and_not_the_camera(app: tuple[Any, KeyBridge, KeyCapturePage], browser: Any) -> None:
    server, bridge, page = app
    url = f"http://127.0.0.1:{server.get_port()}"
    context = browser.new_context(viewport={"width": 900, "height": 600})
    context.set_default_timeout(WAIT * 1e3)
    tab1, token1 = open_tab(context, url, "driver")
    assert bridge.driver == token1
    client_id = page.client_id_for(token1)
    assert client_id is not None
    client = server.get_clients()[client_id]
    kb = tab1.keyboard

    def expect(*keys: str) -> None:
        ok = bridge.wait_until(lambda: bridge.driver_keys() == frozenset(keys), WAIT)
        assert ok, f"bridge saw {sorted(bridge.driver_keys())}, expected {sorted(keys)}"
        time.sleep(0.03)  # and nothing else arrives
        assert bridge.driver_keys() == frozenset(keys)

    pos0 = camera_position(client)

    # Held sets, several keys at once, before and after clicking the 3D canvas.
    kb.down("KeyW")
    expect("KeyW")
    kb.down("ArrowLeft")
    expect("KeyW", "ArrowLeft")
    click_scene(tab1)
    assert tab1.evaluate("document.activeElement.tagName") != "INPUT"
    expect("KeyW", "ArrowLeft")
    kb.down("KeyD")
    expect("KeyW", "ArrowLeft", "KeyD")
    kb.up("ArrowLeft")
    expect("KeyW", "KeyD")
    kb.down("ArrowUp")
    kb.down("ArrowDown")
    expect("KeyW", "KeyD", "ArrowUp", "ArrowDown")
    time.sleep(0.4)  # held long enough that viser's camera would have moved
    for key in ("KeyW", "KeyD", "ArrowUp", "ArrowDown"):
        kb.up(key)
    expect()
    for key in ("KeyS", "KeyA", "ArrowRight"):
        kb.down(key)
    expect("KeyS", "KeyA", "ArrowRight")
    time.sleep(0.4)
    for key in ("KeyS", "KeyA", "ArrowRight"):
        kb.up(key)
    expect()
    time.sleep(0.3)  # let any camera update reach the server
    np.testing.assert_allclose(camera_position(client), pos0, atol=1e-6)

    # Positive control: Q is viser's "camera down" and not ours, so the camera does move.
    kb.down("KeyQ")
    time.sleep(0.4)
    kb.up("KeyQ")
    assert bridge.wait_until(lambda: False, 0.3) is False
    assert np.linalg.norm(camera_position(client) - pos0) > 0.05, "viser's keyboard camera did not react"

    # Typing in a text field is left alone.
    text = tab1.locator("input.mantine-TextInput-input").last  # the "Name" field added above
    text.click()
    kb.type("wasd")
    assert text.input_value() == "wasd"
    assert bridge.driver_keys() == frozenset()
    click_scene(tab1)

    # Shortcut keys arrive as events.
    bridge.poll_events()
    kb.press("KeyR")
    event = bridge.next_event(timeout=WAIT)
    assert event is not None and event.code == "KeyR" and event.token == token1

    # Blur releases all keys.
    kb.down("KeyW")
    expect("KeyW")
    tab1.evaluate("window.dispatchEvent(new Event('blur'))")
    expect()
    kb.up("KeyW")

    # So does hiding the tab (headless Chromium never hides a page, so fake the visibility state).
    kb.down("ArrowUp")
    expect("ArrowUp")
    tab1.evaluate(HIDE_TAB_JS)
    expect()
    tab1.evaluate("delete document.visibilityState")
    kb.up("ArrowUp")

    # Latency: key press in the page -> held set visible in the bridge.
    e2e_ms: list[float] = []
    for _ in range(20):
        t0 = time.perf_counter()
        kb.down("KeyD")
        assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyD"}, WAIT)
        e2e_ms.append((time.perf_counter() - t0) * 1e3)
        kb.up("KeyD")
        assert bridge.wait_until(lambda: bridge.driver_keys() == frozenset(), WAIT)
    info = next(c for c in bridge.clients() if c.token == token1)
    print(
        f"\nkey latency (playwright keyboard.down -> bridge.driver_keys): "
        f"median {statistics.median(e2e_ms):.2f} ms, max {max(e2e_ms):.2f} ms; "
        f"page send -> bridge receive (last change): {info.latency_ms:.2f} ms"
    )
    assert statistics.median(e2e_ms) < 50.0

    # A second tab watches: its keys are seen but ignored.
    tab2, token2 = open_tab(context, url, "watcher")
    assert token2 != token1
    assert "watching" in tab2.locator("#demo-rl-keys-badge").inner_text()
    kb.down("KeyW")
    expect("KeyW")
    tab2.keyboard.down("KeyS")
    assert bridge.wait_until(lambda: bridge.held_keys(token2) == {"KeyS"}, WAIT)
    expect("KeyW")

    # The driver tab closes: its keys are released and the watcher takes over (still holding S).
    tab1.close()
    assert bridge.wait_until(lambda: bridge.driver == token2, WAIT)
    expect("KeyS")
    tab2.wait_for_function("window.__demoRlKeys.state().role === 'driver'", timeout=WAIT * 1e3)
    assert bridge.wait_until(lambda: page.token_for(client_id) is None, WAIT)
    tab2.keyboard.up("KeyS")
    expect()

    # Re-installing the script (what happens when viser reconnects) replaces the old instance.
    client2 = server.get_clients()[page.client_id_for(token2)]
    token3 = bridge.new_token("reinstalled")
    run_javascript(client2, keys_script(token3, bridge.port, host="127.0.0.1"))
    tab2.wait_for_function(f"window.__demoRlKeys.state().token === '{token3}'")
    assert bridge.wait_until(lambda: bridge.driver == token3, WAIT)
    assert bridge.role(token2) == "offline"
    tab2.keyboard.down("KeyA")
    expect("KeyA")
    assert tab2.evaluate("document.querySelectorAll('#demo-rl-keys-badge').length") == 1
    tab2.keyboard.up("KeyA")
    expect()
    context.close()
