"""A websocket server that receives held-key state from the recording page (``keys.js``).

viser has no key-up events, so the page runs a small script that sends the set of held driving keys to this
server over a second websocket on ``127.0.0.1``. Each page carries a per-client *token* (see
:mod:`demo_rl.record.page`); the bridge keeps the held keys of every token with timestamps and arbitrates
which tab drives:

* the first client to connect becomes the **driver**; other tabs are **watchers** (their keys and shortcut
  events are ignored, and their page is told ``watching``);
* a client whose heartbeat is older than :attr:`KeyBridgeConfig.stale_after_s` has its keys released; a
  driver silent for longer than :attr:`KeyBridgeConfig.handover_after_s` hands the role to the
  earliest-connected live client, if there is one; a driver that disconnects hands it on at once.

Any web page open in the same browser can open a websocket to ``127.0.0.1``, so the bridge trusts a connection
only when its handshake carries one of the page's own origins (:attr:`KeyBridgeConfig.allowed_origins`) and its
first frame names a registered token; a frame too large or malformed closes only that connection, and frames
beyond the per-connection rate limit are dropped unread. Every refusal is counted (:meth:`KeyBridge.stats`) and
logged once per connection with its reason (at most 20 lines per 10 s, then a count).

The wire protocol, the settings and the snapshot types live in :mod:`demo_rl.record.keyproto`.

The server runs its own asyncio loop in one thread; every public method is thread-safe.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import itertools
import json
import logging
import queue
import secrets
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed

from demo_rl.errors import RecordError
from demo_rl.record.bridge_connections import BridgeConnections
from demo_rl.record.guard import RefusalLog, origin_refusal
from demo_rl.record.keyproto import (
    CLOSE_MALFORMED,
    CLOSE_REPLACED,
    CLOSE_SILENT,
    CLOSE_UNKNOWN_TOKEN,
    CLOSE_UNREGISTERED,
    BridgeStats,
    ClientInfo,
    KeyBridgeConfig,
    KeyEvent,
    Role,
)

__all__ = [
    "CLOSE_MALFORMED",
    "CLOSE_REPLACED",
    "CLOSE_SILENT",
    "CLOSE_UNKNOWN_TOKEN",
    "CLOSE_UNREGISTERED",
    "BridgeStats",
    "ClientInfo",
    "KeyBridge",
    "KeyBridgeConfig",
    "KeyEvent",
    "RefusalLog",
    "Role",
    "origin_refusal",
]

logger = logging.getLogger(__name__)


@dataclasses.dataclass
class _Client:
    token: str
    label: str | None
    ws: ServerConnection | None = None
    order: int = 0
    keys: frozenset[str] = frozenset()
    seq: int | None = None
    last_seen: float | None = None
    changed_at: float | None = None
    latency_ms: float | None = None
    announced: Role | None = None
    proven: bool = False
    messages: int = 0
    dropped: int = 0


class KeyBridge(BridgeConnections):
    """Websocket server holding the keys each recording page holds, with driver arbitration.

    Typical use::

        with KeyBridge() as bridge:
            token = bridge.new_token(label="client 0")  # injected into the page
            ...
            action = car_action(bridge.driver_keys())
            for event in bridge.poll_events():
                ...
    """

    def __init__(self, config: KeyBridgeConfig | None = None) -> None:
        """Create a stopped bridge.

        Args:
            config: Server settings; defaults to :class:`KeyBridgeConfig()`.
        """
        self._config = config if config is not None else KeyBridgeConfig()
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._clients: dict[str, _Client] = {}
        self._driver: str | None = None
        self._order = itertools.count(1)
        self._events: queue.SimpleQueue[KeyEvent] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop_future: asyncio.Future[None] | None = None
        self._port: int | None = None
        self._start_error: BaseException | None = None
        self._refused: collections.Counter[str] = collections.Counter()
        self._accepted = 0
        self._messages = 0
        self._dropped = 0
        self._log_refusal = RefusalLog("key bridge")

    # ------------------------------------------------------------------ lifecycle

    @property
    def config(self) -> KeyBridgeConfig:
        """The bridge's settings."""
        return self._config

    @property
    def host(self) -> str:
        """The interface the server is bound to."""
        return self._config.host

    @property
    def port(self) -> int:
        """The bound TCP port.

        Raises:
            RecordError: If the bridge is not running.
        """
        if self._port is None:
            raise RecordError("key bridge is not running")
        return self._port

    @property
    def running(self) -> bool:
        """Whether the server thread is running."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> KeyBridge:
        """Bind the socket and start serving in a background thread.

        Returns:
            ``self``, so that ``bridge = KeyBridge().start()`` works.

        Raises:
            RecordError: If already started or the socket cannot be bound (e.g. port in use).
        """
        if self._thread is not None:
            raise RecordError("key bridge already started")
        ready = threading.Event()
        self._start_error = None
        self._thread = threading.Thread(target=self._run, args=(ready,), name="demo-rl-keybridge", daemon=True)
        self._thread.start()
        if not ready.wait(self._config.start_timeout_s):
            self.stop()
            raise RecordError(f"key bridge did not start within {self._config.start_timeout_s} s")
        if self._start_error is not None:
            err = self._start_error
            self._thread.join()
            self._thread = None
            raise RecordError(f"cannot start key bridge on {self._config.host}:{self._config.port}: {err}") from None
        return self

    def stop(self) -> None:
        """Close all connections, stop the server and join its thread (idempotent)."""
        thread, loop, fut = self._thread, self._loop, self._stop_future
        if thread is None:
            return
        if loop is not None and fut is not None:

            def _resolve() -> None:
                if not fut.done():
                    fut.set_result(None)

            with contextlib.suppress(RuntimeError):  # loop already closed
                loop.call_soon_threadsafe(_resolve)
        thread.join(timeout=10.0)
        if thread.is_alive():  # pragma: no cover - would be a bug in shutdown
            logger.warning("key bridge thread did not stop within 10 s")
        self._thread = None
        with self._changed:
            for client in self._clients.values():
                client.ws = None
                client.keys = frozenset()
                client.announced = None
            self._driver = None
            self._port = None
            self._changed.notify_all()

    def __enter__(self) -> KeyBridge:
        """Start the bridge.

        Returns:
            ``self``.
        """
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Stop the bridge."""
        self.stop()

    def _run(self, ready: threading.Event) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._main(ready))
        finally:
            self._loop = None
            loop.close()

    async def _main(self, ready: threading.Event) -> None:
        cfg = self._config
        try:
            server: Server = await serve(
                self._handle,
                cfg.host,
                cfg.port,
                compression=None,
                max_size=cfg.max_message_bytes,
                max_queue=16,
                open_timeout=cfg.hello_timeout_s,
                process_request=self._check_handshake,
            )
        except OSError as exc:
            self._start_error = exc
            ready.set()
            return
        self._port = server.sockets[0].getsockname()[1]
        self._stop_future = asyncio.get_running_loop().create_future()
        watchdog = asyncio.create_task(self._watchdog())
        ready.set()
        try:
            await self._stop_future
        finally:
            watchdog.cancel()
            server.close(close_connections=True)
            await server.wait_closed()
            with contextlib.suppress(asyncio.CancelledError):
                await watchdog

    # ------------------------------------------------------------------ tokens

    def register(self, token: str, label: str | None = None) -> None:
        """Allow pages carrying ``token`` to connect.

        Args:
            token: The per-client secret injected into the page.
            label: Free-form label for diagnostics (e.g. ``"viser client 3"``).
        """
        with self._changed:
            if token not in self._clients:
                self._clients[token] = _Client(token=token, label=label)

    def new_token(self, label: str | None = None) -> str:
        """Create and register a fresh random token.

        Args:
            label: Free-form label for diagnostics.

        Returns:
            The token (URL-safe, 22 characters).
        """
        token = secrets.token_urlsafe(16)
        self.register(token, label)
        return token

    def unregister(self, token: str) -> None:
        """Forget ``token``: release its keys, drop its role and close its connection (code 4003).

        Args:
            token: A token given to :meth:`register`; unknown tokens are ignored.
        """
        with self._changed:
            client = self._clients.pop(token, None)
            if client is None:
                return
            if self._driver == token:
                self._driver = None
            self._changed.notify_all()
            ws, loop = client.ws, self._loop
        if ws is not None and loop is not None:
            with contextlib.suppress(RuntimeError):
                asyncio.run_coroutine_threadsafe(self._close_then_arbitrate(ws, CLOSE_UNREGISTERED), loop)

    # ------------------------------------------------------------------ queries

    def held_keys(self, token: str) -> frozenset[str]:
        """Keys the page with ``token`` holds right now (driver or not).

        Args:
            token: A client token.

        Returns:
            The held ``KeyboardEvent.code`` values; empty if the token is unknown, offline or stale.
        """
        with self._lock:
            client = self._clients.get(token)
            if client is None or not self._is_live(client, time.monotonic()):
                return frozenset()
            return client.keys

    def driver_keys(self) -> frozenset[str]:
        """Keys held by the current driver; empty without a live driver. Watchers' keys never appear here.

        Returns:
            The held ``KeyboardEvent.code`` values.
        """
        with self._lock:
            return self.held_keys(self._driver) if self._driver is not None else frozenset()

    @property
    def driver(self) -> str | None:
        """Token of the current driver, ``None`` if nobody drives."""
        with self._lock:
            return self._driver

    def role(self, token: str) -> Role:
        """The role of ``token``.

        Args:
            token: A client token.

        Returns:
            ``driver``, ``watcher`` or ``offline`` (also for unknown tokens).
        """
        with self._lock:
            client = self._clients.get(token)
            if client is None or client.ws is None:
                return "offline"
            return "driver" if token == self._driver else "watcher"

    def clients(self) -> tuple[ClientInfo, ...]:
        """Snapshot of all registered clients, connected ones first in connection order.

        Returns:
            One :class:`ClientInfo` per registered token.
        """
        with self._lock:
            now = time.monotonic()
            ordered = sorted(self._clients.values(), key=lambda c: (c.ws is None, c.order))
            return tuple(
                ClientInfo(
                    token=c.token,
                    label=c.label,
                    role=self.role(c.token),
                    keys=c.keys if self._is_live(c, now) else frozenset(),
                    last_seen_age_s=None if c.last_seen is None else now - c.last_seen,
                    latency_ms=c.latency_ms,
                    messages=c.messages,
                    dropped=c.dropped,
                )
                for c in ordered
            )

    def set_driver(self, token: str) -> bool:
        """Hand the driver role to a connected client (e.g. from a "take control" button).

        Args:
            token: The client to drive.

        Returns:
            Whether the role changed hands (``False`` if ``token`` is not connected).
        """
        with self._changed:
            client = self._clients.get(token)
            if client is None or client.ws is None:
                return False
            self._driver = token
            self._changed.notify_all()
            loop = self._loop
        if loop is not None:
            with contextlib.suppress(RuntimeError):
                asyncio.run_coroutine_threadsafe(self._announce_roles(), loop)
        return True

    def proven(self, token: str) -> bool:
        """Whether a page holding ``token`` has connected from an allowed origin (since it was registered).

        A viser tab whose token is not proven has not shown that it is the recording page opened in a browser
        (a foreign page can reach viser's websocket too): the recorder ignores its widgets.

        Args:
            token: A client token.

        Returns:
            ``True`` once a connection with the token was accepted; ``False`` for unknown tokens.
        """
        with self._lock:
            client = self._clients.get(token)
            return client is not None and client.proven

    def origin_refusal(self, origin: str | None) -> str | None:
        """Why a connection with ``origin`` would be refused under this bridge's settings, ``None`` if allowed.

        Args:
            origin: An ``Origin`` header, ``None`` if absent.

        Returns:
            The reason (see :func:`origin_refusal`), or ``None``.
        """
        cfg = self._config
        return origin_refusal(origin, cfg.allowed_origins, allow_missing=cfg.allow_missing_origin)

    def stats(self) -> BridgeStats:
        """Counts of accepted and refused connections and of applied and dropped messages (thread-safe)."""
        with self._lock:
            return BridgeStats(
                connections=self._accepted,
                refused=dict(self._refused),
                messages=self._messages,
                dropped=self._dropped,
            )

    def poll_events(self) -> list[KeyEvent]:
        """Take all pending shortcut events (non-blocking).

        Returns:
            The events in arrival order.
        """
        out: list[KeyEvent] = []
        while True:
            try:
                out.append(self._events.get_nowait())
            except queue.Empty:
                return out

    def next_event(self, timeout: float | None = None) -> KeyEvent | None:
        """Wait for the next shortcut event.

        Args:
            timeout: Maximum wait (s); ``None`` waits forever.

        Returns:
            The event, or ``None`` on timeout.
        """
        try:
            return self._events.get(timeout=timeout)
        except queue.Empty:
            return None

    def wait_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Block until ``predicate()`` is true, re-checking whenever the bridge state changes.

        ``predicate`` may call the query methods of this bridge.

        Args:
            predicate: Condition to wait for.
            timeout: Maximum wait (s).

        Returns:
            The last value of ``predicate()``.
        """
        with self._changed:
            return self._changed.wait_for(predicate, timeout)

    # ------------------------------------------------------------------ internals

    def _is_live(self, client: _Client, now: float, within_s: float | None = None) -> bool:
        limit = self._config.stale_after_s if within_s is None else within_s
        return client.ws is not None and client.last_seen is not None and now - client.last_seen <= limit

    def _arbitrate(self, now: float) -> None:
        """Re-pick the driver (lock held): keep a connected driver heard from within the hand-over time, else
        the earliest-connected live client."""
        live = sorted((c for c in self._clients.values() if self._is_live(c, now)), key=lambda c: c.order)
        current = self._clients.get(self._driver) if self._driver is not None else None
        if current is not None and self._is_live(current, now, self._config.handover_after_s):
            return
        if current is not None and current.ws is not None and not live:
            return  # a stale driver with nobody to take over keeps the role (its keys are released)
        new = live[0].token if live else None
        if new != self._driver:
            logger.info("key bridge: driver %s -> %s", self._driver, new)
            self._driver = new
            self._changed.notify_all()

    async def _announce_roles(self) -> None:
        with self._changed:
            self._arbitrate(time.monotonic())
            sends: list[tuple[ServerConnection, Role]] = []
            for client in self._clients.values():
                if client.ws is None:
                    continue
                role: Role = "driver" if client.token == self._driver else "watcher"
                if role != client.announced:
                    client.announced = role
                    sends.append((client.ws, role))
        for ws, role in sends:
            with contextlib.suppress(ConnectionClosed):
                await ws.send(json.dumps({"type": "role", "role": role}))

    async def _close_then_arbitrate(self, ws: ServerConnection, code: int) -> None:
        with contextlib.suppress(ConnectionClosed):
            await ws.close(code)
        await self._announce_roles()

    async def _watchdog(self) -> None:
        while True:
            await asyncio.sleep(self._config.watchdog_period_s)
            with self._changed:
                now = time.monotonic()
                for client in self._clients.values():
                    if client.keys and not self._is_live(client, now):
                        client.keys = frozenset()
                        client.changed_at = now
                        self._changed.notify_all()
            await self._announce_roles()

    def _attach(self, token: str, ws: ServerConnection) -> tuple[bool, ServerConnection | None]:
        with self._changed:
            client = self._clients.get(token)
            if client is None:
                if not self._config.accept_unknown_tokens:
                    return False, None
                client = self._clients[token] = _Client(token=token, label=None)
            old = client.ws
            client.ws = ws
            client.proven = True
            self._accepted += 1
            client.order = next(self._order)
            client.announced = None
            client.keys = frozenset()
            client.seq = None  # a new connection restarts the ordering
            self._changed.notify_all()
            return True, old

    def _detach(self, token: str, ws: ServerConnection) -> None:
        with self._changed:
            client = self._clients.get(token)
            if client is None or client.ws is not ws:
                return
            client.ws = None
            client.keys = frozenset()
            client.announced = None
            if self._driver == token:
                self._driver = None
            self._changed.notify_all()

    def _apply(self, token: str, msg: dict[str, Any]) -> None:
        """Apply one validated page message (state update and/or event)."""
        now_mono, now_wall = time.monotonic(), time.time()
        with self._changed:
            client = self._clients.get(token)
            if client is None:
                return
            self._messages += 1
            client.messages += 1
            seq = msg.get("seq")
            if isinstance(seq, int):
                if client.seq is not None and seq <= client.seq:
                    return  # duplicate or out of order
                client.seq = seq
            client.last_seen = now_mono
            t = msg.get("t")
            keys = frozenset(msg.get("keys", ()))
            if keys != client.keys:
                client.keys = keys
                client.changed_at = now_mono
                client.latency_ms = now_wall * 1e3 - t if isinstance(t, int | float) else None
            self._arbitrate(now_mono)
            if msg.get("type") == "event" and token == self._driver:
                self._events.put(
                    KeyEvent(
                        token=token,
                        code=msg["code"],
                        seq=seq if isinstance(seq, int) else -1,
                        client_time_ms=float(t) if isinstance(t, int | float) else now_wall * 1e3,
                        received_at=now_wall,
                    )
                )
            self._changed.notify_all()
