"""A foreign web page in headless Chromium tries the recorder's websockets.

The page is served from another origin (a second local HTTP server) and opens websockets to viser's port and to
the key bridge, as any page open in the same browser can: Chromium lets it connect to 127.0.0.1 and sends its own
``Origin``. The bridge refuses the handshake, viser's connection is closed with 1008 before a single message is
exchanged, and nothing reaches the recorder.
"""

from __future__ import annotations

import http.server
import json
import logging
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.record.browser import CHROMIUM, launch_chromium

pytestmark = [
    pytest.mark.browser,
    pytest.mark.timeout(300),
    pytest.mark.skipif(not CHROMIUM.exists(), reason=f"browser test needs Chromium at {CHROMIUM}"),
]

playwright_sync = pytest.importorskip("playwright.sync_api", reason="browser test needs Python playwright")

import viser  # noqa: E402

from demo_rl.record.page import CLOSE_POLICY  # noqa: E402
from demo_rl.record.recorder import Recorder  # noqa: E402
from tests.record.test_recorder import config  # noqa: E402

WAIT = 20.0  # s
ATTACK_JS = """
([viserUrl, bridgeUrl, protocol]) => new Promise((resolve) => {
  const out = {};
  let pending = 2;
  function watch(name, ws) {
    out[name] = {opened: false, messages: 0};
    ws.onopen = () => {
      out[name].opened = true;
      if (name === "bridge") ws.send(JSON.stringify({type: "keys", token: "guess", keys: ["KeyW"], seq: 1}));
    };
    ws.onmessage = () => { out[name].messages += 1; };
    ws.onclose = (ev) => {
      out[name].code = ev.code;
      if (--pending === 0) resolve(out);
    };
  }
  watch("viser", new WebSocket(viserUrl, protocol));
  watch("bridge", new WebSocket(bridgeUrl));
})
"""


@pytest.fixture
def foreign_site(tmp_path: Path) -> Iterator[str]:
    """An HTTP server on another port: another origin, as far as the browser is concerned."""
    (tmp_path / "index.html").write_text("<!doctype html><title>somewhere else</title><p>hello</p>", encoding="utf-8")

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, directory=str(tmp_path), **kwargs)

        def log_message(self, format: str, *args: Any) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def test_a_foreign_page_in_the_browser_reaches_nothing(
    tmp_path: Path, foreign_site: str, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING)
    with (
        Recorder(config(tmp_path / "demos.h5", start_recording=True)) as rec,
        playwright_sync.sync_playwright() as p,
    ):
        browser = launch_chromium(p)
        try:
            tab = browser.new_page()
            tab.goto(foreign_site + "/", timeout=WAIT * 1e3)
            bridge = rec.session.bridge
            result = tab.evaluate(
                ATTACK_JS,
                [f"ws://127.0.0.1:{rec.port}", f"ws://127.0.0.1:{bridge.port}", f"viser-v{viser.__version__}"],
            )
        finally:
            browser.close()
        print("\nforeign page:", json.dumps(result))
        # viser completed the handshake (the browser allowed it) but closed it at once: no message either way.
        assert result["viser"] == {"opened": True, "messages": 0, "code": CLOSE_POLICY}
        # The bridge refused the handshake itself (the browser reports 1006 for a failed handshake).
        assert result["bridge"]["opened"] is False and result["bridge"]["code"] == 1006
        time.sleep(0.2)
        assert rec.session.page.refused() == 1
        assert bridge.stats().refused == {"foreign origin": 1}
        assert bridge.stats().connections == 0 and not bridge.clients()  # no token was ever issued
        assert rec.status().episode_steps == 0 and rec.status().paused  # nothing drove
        lines = [r.getMessage() for r in caplog.records]
        assert sum(f"Origin '{foreign_site}'" in line for line in lines) == 2  # logged by viser's check and the bridge
