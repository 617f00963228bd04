"""Tests of the key bridge with plain websockets clients (no browser).

The hostile cases (foreign origins, bad tokens, bad frames, floods) are in ``test_hostile.py``.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Origin

from demo_rl.errors import RecordError
from demo_rl.record.keybridge import (
    CLOSE_MALFORMED,
    CLOSE_REPLACED,
    CLOSE_SILENT,
    CLOSE_UNKNOWN_TOKEN,
    CLOSE_UNREGISTERED,
    KeyBridge,
    KeyBridgeConfig,
)
from demo_rl.record.keyproto import parse_message

WAIT = 2.0  # s, upper bound for anything that should happen "at once"
TEST_ORIGIN = "http://127.0.0.1:8080"
"""The origin the test bridges allow (the page they pretend to serve)."""


def page_origin(bridge: KeyBridge) -> str | None:
    """The origin a page of ``bridge`` sends: its first allowed origin (``None`` if it allows none)."""
    origins = bridge.config.allowed_origins
    return origins[0] if origins else None


def open_ws(bridge: KeyBridge, origin: str | None = TEST_ORIGIN) -> ClientConnection:
    """A raw websocket to ``bridge`` whose handshake carries ``origin`` (none if ``None``)."""
    return connect(
        f"ws://127.0.0.1:{bridge.port}", origin=None if origin is None else Origin(origin), open_timeout=WAIT
    )


class FakePage:
    """A websocket client speaking the page protocol, with an optional heartbeat thread.

    Its handshake carries the bridge's first allowed origin, as the recording page's would.
    """

    def __init__(self, bridge: KeyBridge, token: str, *, heartbeat_s: float | None = None) -> None:
        self.token = token
        self.ws: ClientConnection = open_ws(bridge, page_origin(bridge))
        self.seq = 0
        self.keys: list[str] = []
        self.roles: list[str] = []
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._reader, daemon=True)]
        if heartbeat_s is not None:
            self._threads.append(threading.Thread(target=self._heartbeat, args=(heartbeat_s,), daemon=True))
        self.send("keys")
        for t in self._threads:
            t.start()

    def send(self, type_: str, keys: list[str] | None = None, **extra: Any) -> None:
        with self._send_lock:
            if keys is not None:
                self.keys = sorted(keys)
            self.seq += 1
            msg = {
                "type": type_,
                "token": self.token,
                "keys": self.keys,
                "seq": self.seq,
                "t": time.time() * 1e3,
            }
            msg.update(extra)
            self.ws.send(json.dumps(msg))

    def _heartbeat(self, period: float) -> None:
        while not self._stop.wait(period):
            try:
                self.send("heartbeat")
            except ConnectionClosed:
                return

    def _reader(self) -> None:
        try:
            for raw in self.ws:
                msg = json.loads(raw)
                if msg.get("type") == "role":
                    self.roles.append(msg["role"])
        except ConnectionClosed:
            pass

    @property
    def role(self) -> str | None:
        return self.roles[-1] if self.roles else None

    def close(self) -> None:
        self._stop.set()
        self.ws.close()
        for t in self._threads:
            t.join(timeout=WAIT)


def wait_for(predicate: Any, timeout: float = WAIT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.002)
    return bool(predicate())


@pytest.fixture
def bridge() -> Iterator[KeyBridge]:
    with KeyBridge(
        KeyBridgeConfig(stale_after_s=0.3, handover_after_s=0.8, watchdog_period_s=0.02, allowed_origins=(TEST_ORIGIN,))
    ) as b:
        yield b


def bridge_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "demo-rl-keybridge"]


def test_start_stop_ephemeral_port_no_leaked_threads() -> None:
    before = len(bridge_threads())
    b = KeyBridge().start()
    assert b.running
    assert b.port > 0
    assert b.host == "127.0.0.1"
    assert len(bridge_threads()) == before + 1
    with pytest.raises(RecordError, match="already started"):
        b.start()
    b.stop()
    b.stop()  # idempotent
    assert not b.running
    assert len(bridge_threads()) == before
    with pytest.raises(RecordError, match="not running"):
        _ = b.port


def test_port_in_use_raises_record_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(RecordError, match=str(port)):
            KeyBridge(KeyBridgeConfig(port=port)).start()
    assert not bridge_threads()


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="stale_after_s"):
        KeyBridgeConfig(stale_after_s=0)
    with pytest.raises(ValueError, match="handover_after_s"):
        KeyBridgeConfig(stale_after_s=2.0, handover_after_s=1.0)
    with pytest.raises(ValueError, match="port"):
        KeyBridgeConfig(port=70000)
    with pytest.raises(ValueError, match="max_messages_per_s"):
        KeyBridgeConfig(max_messages_per_s=0)
    with pytest.raises(ValueError, match="max_message_bytes"):
        KeyBridgeConfig(max_message_bytes=10)
    with pytest.raises(ValueError, match="message_burst"):
        KeyBridgeConfig(message_burst=0)
    with pytest.raises(ValueError, match="allowed_origins"):
        KeyBridgeConfig(allowed_origins=("null",))
    assert KeyBridgeConfig(allowed_origins=("HTTP://LocalHost:80/", "http://localhost")).allowed_origins == (
        "http://localhost",
    )


BRACKETS = "[" * 1000 + "]" * 1000
"""Issue 34's frame: 2,000 bytes of nested brackets (json.loads raised RecursionError: a traceback, close 1011)."""


def _short(value: object) -> str:
    return repr(value)[:24]


@pytest.mark.parametrize("frame", [BRACKETS, "{" * 2000, "[" * 1000 + '"'], ids=_short)
def test_a_first_frame_that_cannot_be_decoded_is_a_counted_refusal(
    bridge: KeyBridge, frame: str, caplog: pytest.LogCaptureFixture
) -> None:
    with open_ws(bridge) as ws:
        ws.send(frame)
        with pytest.raises(ConnectionClosed) as info:
            ws.recv(timeout=WAIT)
    assert info.value.rcvd is not None and info.value.rcvd.code == CLOSE_UNKNOWN_TOKEN
    assert bridge.wait_until(lambda: bridge.stats().refused == {"malformed frame": 1}, WAIT)
    assert "Traceback" not in caplog.text and "RecursionError" not in caplog.text
    assert bridge.driver is None


def test_unknown_token_is_rejected(bridge: KeyBridge) -> None:
    with open_ws(bridge) as ws:
        ws.send(json.dumps({"type": "keys", "token": "nope", "keys": ["KeyW"], "seq": 1}))
        with pytest.raises(ConnectionClosed) as info:
            ws.recv(timeout=WAIT)
    assert info.value.rcvd is not None and info.value.rcvd.code == CLOSE_UNKNOWN_TOKEN
    assert bridge.driver is None
    assert bridge.driver_keys() == frozenset()


def test_a_silent_connection_is_closed_with_a_code_the_page_retries() -> None:
    """No first frame within hello_timeout_s: closed with CLOSE_SILENT, which keys.js does not list among the codes
    it never reconnects after (a tab starved by a busy machine sends its token late, and must get back in)."""
    config = KeyBridgeConfig(hello_timeout_s=0.2, allowed_origins=(TEST_ORIGIN,))
    with KeyBridge(config) as b, open_ws(b) as ws, pytest.raises(ConnectionClosed) as info:
        ws.recv(timeout=WAIT)
    assert info.value.rcvd is not None and info.value.rcvd.code == CLOSE_SILENT
    keys_js = (Path(__file__).parents[2] / "demo_rl" / "record" / "web" / "keys.js").read_text()
    no_reconnect = keys_js.split("NO_RECONNECT = new Set([", 1)[1].split("]", 1)[0]
    assert str(CLOSE_SILENT) not in no_reconnect and str(CLOSE_UNKNOWN_TOKEN) in no_reconnect


def test_keys_roles_and_arbitration(bridge: KeyBridge) -> None:
    t1, t2 = bridge.new_token("one"), bridge.new_token("two")
    assert bridge.role(t1) == "offline"
    p1 = FakePage(bridge, t1, heartbeat_s=0.05)
    assert wait_for(lambda: p1.role == "driver")
    assert bridge.driver == t1
    p2 = FakePage(bridge, t2, heartbeat_s=0.05)
    assert wait_for(lambda: p2.role == "watcher")
    assert bridge.role(t2) == "watcher"

    p1.send("keys", ["KeyW", "KeyA"])
    assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyW", "KeyA"}, WAIT)
    assert bridge.held_keys(t1) == {"KeyW", "KeyA"}

    p2.send("keys", ["KeyS"])
    assert bridge.wait_until(lambda: bridge.held_keys(t2) == {"KeyS"}, WAIT)
    assert bridge.driver_keys() == {"KeyW", "KeyA"}  # the watcher's keys are ignored

    p1.send("keys", [])
    assert bridge.wait_until(lambda: bridge.driver_keys() == frozenset(), WAIT)

    # The driver leaves: its keys go, the watcher takes over.
    p1.send("keys", ["KeyD"])
    assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyD"}, WAIT)
    p1.close()
    assert bridge.wait_until(lambda: bridge.driver == t2, WAIT)
    assert bridge.held_keys(t1) == frozenset()
    assert wait_for(lambda: p2.role == "driver")
    assert bridge.driver_keys() == {"KeyS"}
    infos = {c.token: c for c in bridge.clients()}
    assert infos[t1].role == "offline"
    assert infos[t2].role == "driver"
    assert infos[t2].latency_ms is not None
    p2.close()
    assert bridge.wait_until(lambda: bridge.driver is None, WAIT)


def test_stale_driver_released_and_role_passes(bridge: KeyBridge) -> None:
    t1, t2 = bridge.new_token(), bridge.new_token()
    p1 = FakePage(bridge, t1)  # no heartbeat: goes stale after 0.3 s
    p1.send("keys", ["ArrowUp"])
    assert bridge.wait_until(lambda: bridge.driver_keys() == {"ArrowUp"}, WAIT)
    t0 = time.monotonic()
    assert bridge.wait_until(lambda: bridge.driver_keys() == frozenset(), WAIT)
    assert 0.2 < time.monotonic() - t0 < 0.6
    assert bridge.driver == t1  # nobody else: the stale driver keeps the role
    p2 = FakePage(bridge, t2, heartbeat_s=0.05)
    assert wait_for(lambda: p2.role is not None)
    if time.monotonic() - t0 < 0.7:  # p2 is live but p1 is within its hand-over time: p1 still drives
        assert bridge.driver == t1 and p2.roles[0] == "watcher"
    assert bridge.wait_until(lambda: bridge.driver == t2, WAIT)
    assert time.monotonic() - t0 >= 0.8 - 0.05  # silent since t0 (its last message), allowing the watchdog tick
    assert wait_for(lambda: p1.role == "watcher" and p2.role == "driver")
    p1.send("keys", ["KeyW"])  # p1 is fresh again but stays a watcher
    assert bridge.wait_until(lambda: bridge.held_keys(t1) == {"KeyW"}, WAIT)
    assert bridge.driver == t2
    assert bridge.driver_keys() == frozenset()
    p1.close()
    p2.close()


def test_set_driver(bridge: KeyBridge) -> None:
    t1, t2 = bridge.new_token(), bridge.new_token()
    p1, p2 = FakePage(bridge, t1, heartbeat_s=0.05), FakePage(bridge, t2, heartbeat_s=0.05)
    assert wait_for(lambda: p1.role == "driver" and p2.role == "watcher")
    assert bridge.set_driver(t2)
    assert wait_for(lambda: p1.role == "watcher" and p2.role == "driver")
    assert not bridge.set_driver("unknown")
    p1.close()
    p2.close()


def test_events_only_from_driver(bridge: KeyBridge) -> None:
    t1, t2 = bridge.new_token(), bridge.new_token()
    p1, p2 = FakePage(bridge, t1, heartbeat_s=0.05), FakePage(bridge, t2, heartbeat_s=0.05)
    assert wait_for(lambda: p2.role == "watcher")
    p2.send("event", code="KeyN")
    p1.send("event", code="KeyR")
    event = bridge.next_event(timeout=WAIT)
    assert event is not None
    assert (event.token, event.code) == (t1, "KeyR")
    assert event.received_at >= event.client_time_ms / 1e3 - 0.01
    time.sleep(0.05)
    assert bridge.poll_events() == []
    p1.close()
    p2.close()


def test_out_of_order_messages_are_dropped(bridge: KeyBridge) -> None:
    token = bridge.new_token()
    page = FakePage(bridge, token, heartbeat_s=0.05)
    page.send("keys", ["KeyW"])
    assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyW"}, WAIT)
    page.ws.send(json.dumps({"type": "keys", "token": token, "keys": ["KeyA"], "seq": 1}))  # old seq
    page.send("keys", ["KeyW", "KeyD"])
    assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyW", "KeyD"}, WAIT)
    assert bridge.held_keys(token) == {"KeyW", "KeyD"}
    page.close()


@pytest.mark.parametrize(
    "frame",
    [
        "not json",
        json.dumps({"type": "keys", "token": "TOKEN", "keys": "KeyS"}),
        json.dumps({"type": "keys", "token": "TOKEN", "keys": ["x" * 100]}),
        json.dumps({"type": "keys", "token": "other", "keys": ["KeyD"]}),
        BRACKETS,
        "[" * 2000,
        json.dumps({"type": "keys", "token": "TOKEN", "keys": []})[:-1] + ', "x": ' + "[" * 900 + "]" * 900 + "}",
    ],
    ids=_short,
)
def test_a_malformed_frame_closes_only_its_connection(bridge: KeyBridge, frame: str) -> None:
    token, other = bridge.new_token(), bridge.new_token()
    page = FakePage(bridge, token, heartbeat_s=0.05)
    assert wait_for(lambda: page.role == "driver")
    watcher = FakePage(bridge, other, heartbeat_s=0.05)
    assert wait_for(lambda: watcher.role == "watcher")
    watcher.ws.send(frame.replace("TOKEN", other))
    assert wait_for(lambda: not watcher._threads[0].is_alive())  # its reader saw the close
    assert watcher.ws.close_code == CLOSE_MALFORMED
    assert wait_for(lambda: bridge.role(other) == "offline")  # the server detaches it just after closing
    assert bridge.stats().refused == {"malformed frame": 1}
    page.send("keys", ["KeyW"])  # the other connection is untouched
    assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyW"}, WAIT)
    assert bridge.driver == token
    page.close()
    watcher.close()


def test_unregister_closes_connection(bridge: KeyBridge) -> None:
    token = bridge.new_token()
    with open_ws(bridge) as ws:
        ws.send(json.dumps({"type": "keys", "token": token, "keys": ["KeyW"], "seq": 1}))
        assert json.loads(ws.recv(timeout=WAIT)) == {"type": "role", "role": "driver"}
        bridge.unregister(token)
        assert bridge.driver_keys() == frozenset()
        with pytest.raises(ConnectionClosed) as info:
            ws.recv(timeout=WAIT)
    assert info.value.rcvd is not None and info.value.rcvd.code == CLOSE_UNREGISTERED
    assert bridge.role(token) == "offline"


def test_second_connection_replaces_first(bridge: KeyBridge) -> None:
    token = bridge.new_token()
    with open_ws(bridge) as old:
        old.send(json.dumps({"type": "keys", "token": token, "keys": ["KeyW"], "seq": 5}))
        assert json.loads(old.recv(timeout=WAIT))["role"] == "driver"
        with open_ws(bridge) as new:
            new.send(json.dumps({"type": "keys", "token": token, "keys": ["KeyS"], "seq": 1}))
            with pytest.raises(ConnectionClosed) as info:
                old.recv(timeout=WAIT)
            assert info.value.rcvd is not None and info.value.rcvd.code == CLOSE_REPLACED
            assert json.loads(new.recv(timeout=WAIT))["role"] == "driver"
            assert bridge.wait_until(lambda: bridge.driver_keys() == {"KeyS"}, WAIT)


def test_stop_closes_clients() -> None:
    b = KeyBridge(KeyBridgeConfig(allowed_origins=(TEST_ORIGIN,))).start()
    token = b.new_token()
    page = FakePage(b, token)
    assert wait_for(lambda: page.role == "driver")
    b.stop()
    assert b.driver is None
    assert b.held_keys(token) == frozenset()
    assert wait_for(lambda: not page._threads[0].is_alive())  # the reader saw the connection close
    page.close()


def test_accept_unknown_tokens() -> None:
    with KeyBridge(KeyBridgeConfig(accept_unknown_tokens=True, allowed_origins=(TEST_ORIGIN,))) as b:
        page = FakePage(b, "free-token")
        page.send("keys", ["KeyA"])
        assert b.wait_until(lambda: b.driver_keys() == {"KeyA"}, WAIT)
        page.close()


@pytest.mark.parametrize(
    "raw",
    [
        "not json",
        "[]",
        json.dumps({"keys": []}),
        json.dumps({"token": 1}),
        json.dumps({"token": "t", "keys": "KeyW"}),
        json.dumps({"token": "t", "keys": [""]}),
        json.dumps({"token": "t", "keys": ["K"] * 17}),
        json.dumps({"token": "t", "seq": True}),
        json.dumps({"token": "t", "seq": 1.5}),
        json.dumps({"token": "t", "t": "now"}),
        json.dumps({"token": "t", "type": "event"}),
        b"\xff\xfe",
        BRACKETS,
        "[" * 100_000,
        json.dumps({"token": "t", "keys": [[[["KeyW"]]]]}),
        b"\x00" * 10,
        1234,  # not a frame at all
    ],
    ids=_short,
)
def test_parse_message_rejects(raw: Any) -> None:
    assert parse_message(raw, max_keys=16) is None


def test_parse_message_accepts() -> None:
    msg = {"type": "event", "token": "t", "keys": ["KeyW"], "seq": 3, "t": 1.5e12, "code": "KeyR"}
    assert parse_message(json.dumps(msg), max_keys=16) == msg
