"""Hostile clients of the recording page, for ``test_hostile.py``: a bare viser client and a flooder.

* :class:`ViserClient` speaks viser 1.1.1's websocket protocol from Python, as a script on a foreign web page
  could (it needs no viser page, only a websocket and msgpack): it sends the first camera message, collects the
  GUI buttons and the bridge token that ``keys.js`` would receive, and presses buttons.
* ``python -m tests.record.hostile flood URL --origin O --token T --rate 1000`` floods the key bridge with valid
  page messages (keys, shortcut events, heartbeats) at a fixed rate from a separate process, as a second tab
  gone wrong would; ``--mode connect`` instead opens handshakes (with ``--origin``) at that rate. It prints
  ``ready`` once it runs, and on SIGINT or after ``--seconds`` one JSON line: what it sent, how fast, and how
  the server answered.
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import signal
import sys
import time
from collections.abc import Callable
from types import FrameType
from typing import Any

import msgspec
import zstandard
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Origin, Subprotocol

_TOKEN_IN_SCRIPT = re.compile(r'"token": "([^"]+)"')
FLOOD_KEYS = (["KeyS"], ["KeyA", "KeyS"], ["ArrowDown", "KeyD"], [])
"""Held sets the flooder claims (a watcher's keys: they must never drive)."""
FLOOD_EVENTS = ("KeyR", "KeyX", "KeyN", "KeyE", "Backspace")
"""Shortcut events the flooder sends: start/stop, discard, new map, end & keep."""


def _origin(origin: str | None) -> Origin | None:
    return None if origin is None else Origin(origin)


def decode_viser_frame(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server → client frame of viser 1.1.1 (zstd-compressed msgpack + binary buffers)."""
    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + compressed], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


class ViserClient:
    """A viser client without a browser: what a script on another web page can do with viser's websocket."""

    def __init__(self, port: int, origin: str | None, timeout: float = 10.0) -> None:
        """Open the websocket (with ``origin`` in the handshake) and send the first camera message.

        Args:
            port: The viser server's port on 127.0.0.1.
            origin: The ``Origin`` header; ``None`` sends none.
            timeout: Handshake timeout (s).
        """
        import viser
        from viser._messages import ViewerCameraMessage

        self.messages: list[dict[str, Any]] = []
        self.buttons: dict[str, str] = {}
        self.token: str | None = None
        self.closed: ConnectionClosed | None = None
        self.ws: ClientConnection = connect(
            f"ws://127.0.0.1:{port}",
            origin=_origin(origin),
            subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
            open_timeout=timeout,
            max_size=None,
        )
        camera = ViewerCameraMessage(
            (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 10.0), 1.0, 0.01, 100.0, 480, 640, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
        )
        self._send(camera.as_serializable_dict())

    def _send(self, message: dict[str, Any]) -> None:
        try:
            self.ws.send(msgspec.msgpack.encode(message))
        except ConnectionClosed as exc:
            self.closed = exc

    def pump(self, until: Callable[[], bool], timeout: float) -> bool:
        """Read messages until ``until()`` holds, the connection closes or ``timeout`` (s) passes.

        Returns:
            The last value of ``until()``.
        """
        deadline = time.monotonic() + timeout
        while not until() and self.closed is None and time.monotonic() < deadline:
            try:
                frame = self.ws.recv(timeout=max(0.01, min(0.5, deadline - time.monotonic())))
            except TimeoutError:
                continue
            except ConnectionClosed as exc:
                self.closed = exc
                break
            if not isinstance(frame, bytes):
                continue
            for message in decode_viser_frame(frame):
                self.messages.append(message)
                if message.get("type") == "GuiButtonMessage":
                    self.buttons[message["props"]["label"]] = message["uuid"]
                elif message.get("type") == "RunJavascriptMessage" and "installDemoRlKeys" in message["source"]:
                    found = _TOKEN_IN_SCRIPT.search(message["source"])
                    self.token = found.group(1) if found else None
        return until()

    def click(self, label: str) -> None:
        """Press the GUI button labelled ``label`` (as the page does: a ``GuiUpdateMessage`` of its value)."""
        from viser._messages import GuiUpdateMessage

        self._send(GuiUpdateMessage(self.buttons[label], {"value": True}).as_serializable_dict())

    @property
    def close_code(self) -> int | None:
        """The close code the server sent, ``None`` while open."""
        if self.closed is None:
            return None
        return self.closed.rcvd.code if self.closed.rcvd is not None else -1

    def close(self) -> None:
        """Close the websocket."""
        self.ws.close()


# --------------------------------------------------------------------------------------------- the flooder
class _Stop(Exception):
    pass


def _on_signal(signum: int, frame: FrameType | None) -> None:
    raise _Stop


def _paced(rate: float, seconds: float) -> Any:
    """Yield the number of messages due every 10 ms on an absolute grid, for ``seconds``."""
    t0 = time.perf_counter()
    sent = 0
    while True:
        now = time.perf_counter()
        if now - t0 >= seconds:
            return
        due = int((now - t0) * rate) + 1 - sent
        if due > 0:
            yield due
            sent += due
        time.sleep(0.01)


def flood_messages(url: str, origin: str | None, token: str, rate: float, seconds: float) -> dict[str, Any]:
    """Send valid page messages at ``rate`` per second over one connection; see the module docstring."""
    report: dict[str, Any] = {"mode": "messages", "sent": 0, "closed": None}
    ws = connect(url, origin=_origin(origin), open_timeout=10.0)
    seq = itertools.count(1)
    kinds = itertools.cycle(("keys", "event", "heartbeat", "keys", "event"))
    keys = itertools.cycle(FLOOD_KEYS)
    events = itertools.cycle(FLOOD_EVENTS)
    ws.send(json.dumps({"type": "heartbeat", "token": token, "keys": [], "seq": next(seq), "t": time.time() * 1e3}))
    print("ready", flush=True)
    t0 = time.perf_counter()
    try:
        for due in _paced(rate, seconds):
            for _ in range(due):
                msg: dict[str, Any] = {"type": next(kinds), "token": token, "keys": next(keys), "seq": next(seq)}
                msg["t"] = time.time() * 1e3
                if msg["type"] == "event":
                    msg["code"] = next(events)
                ws.send(json.dumps(msg))
                report["sent"] += 1
    except ConnectionClosed as exc:
        report["closed"] = exc.rcvd.code if exc.rcvd is not None else -1
    except _Stop:
        pass
    report["seconds"] = time.perf_counter() - t0
    ws.close()
    return report


def flood_connections(url: str, origin: str | None, rate: float, seconds: float) -> dict[str, Any]:
    """Open websocket handshakes at ``rate`` per second and count how the server answered them."""
    report: dict[str, Any] = {"mode": "connect", "sent": 0, "statuses": {}}
    statuses: dict[str, int] = report["statuses"]
    print("ready", flush=True)
    t0 = time.perf_counter()
    try:
        for due in _paced(rate, seconds):
            for _ in range(due):
                report["sent"] += 1
                try:
                    with connect(url, origin=_origin(origin), open_timeout=5.0):
                        key = "opened"
                except InvalidStatus as exc:
                    key = str(exc.response.status_code)
                except (OSError, TimeoutError) as exc:
                    key = type(exc).__name__
                statuses[key] = statuses.get(key, 0) + 1
    except _Stop:
        pass
    report["seconds"] = time.perf_counter() - t0
    return report


def main(argv: list[str] | None = None) -> int:
    """The flooder's command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m tests.record.hostile")
    sub = parser.add_subparsers(dest="command", required=True)
    flood = sub.add_parser("flood", help="flood a key bridge")
    flood.add_argument("url")
    flood.add_argument("--origin", default=None)
    flood.add_argument("--token", default="")
    flood.add_argument("--rate", type=float, default=1000.0, help="messages (or handshakes) per second")
    flood.add_argument("--seconds", type=float, default=60.0)
    flood.add_argument("--mode", choices=("messages", "connect"), default="messages")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    if args.mode == "messages":
        report = flood_messages(args.url, args.origin, args.token, args.rate, args.seconds)
    else:
        report = flood_connections(args.url, args.origin, args.rate, args.seconds)
    report["rate"] = report["sent"] / report["seconds"] if report["seconds"] > 0 else 0.0
    print(json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
