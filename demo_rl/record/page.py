"""Install the key-capture script (``keys.js``) into every page of a running viser server, and the loading notice.

viser 1.1.1 has no public way to run a script in the page: ``gui.add_html`` sets ``innerHTML``, which never
executes ``<script>`` tags. What works is viser's own private ``RunJavascriptMessage`` (``viser._messages``),
which the client evaluates with ``new Function(source)()`` -- viser uses it to ship ``plotly.min.js``. It is
sent to one client through that client's connection, so every tab gets its own token. This is private API:
viser is pinned to 1.1.1 and ``tests/record/test_keybridge_browser.py`` checks it in a real browser.

:func:`install_loading_notice` broadcasts ``loading.js`` the same way (through the server's message buffer, so
viser replays it to every tab that connects later, ahead of the scene drawn after it): a "Loading the maze…"
notice that ``keys.js`` takes down once the scene has been drawn.

**Origin check on viser's websocket.** viser 1.1.1 accepts websocket connections from any ``Origin``, so any web
page open in the same browser could become a viser client, receive its tab's bridge token in ``keys.js`` and
press the recorder's buttons. :class:`KeyCapturePage` therefore hooks viser's low-level connect callback
(private ``server._websock_server``; it runs in viser's event loop before viser reads the client's first
message) and closes (1008) every connection whose ``Origin`` the bridge would refuse: such a client gets no
token, no panel, and none of its messages is handled.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import functools
import json
import logging
import threading
import warnings
from importlib import resources
from typing import TYPE_CHECKING, Any

import viser

from demo_rl.errors import RecordError
from demo_rl.keymap import KEY_NAMES, SHORTCUTS
from demo_rl.record.keybridge import KeyBridge, RefusalLog
from demo_rl.record.keyproto import ANY_INTERFACE

if TYPE_CHECKING:
    from viser._messages import Message

logger = logging.getLogger(__name__)

VISER_VERSION_TESTED = "1.1.1"
"""The viser version whose private script-injection message this module was checked against."""

KEYS_JS_RESOURCE = ("demo_rl.record", "web/keys.js")
"""The page script, as package data: ``(package, path inside it)`` for :mod:`importlib.resources`."""
LOADING_JS_RESOURCE = ("demo_rl.record", "web/loading.js")
"""The loading notice's script, as package data."""

_DISPOSE_JS = "if (window.__demoRlKeys) { window.__demoRlKeys.dispose(); }"
CLOSE_POLICY = 1008
"""Close code (policy violation) for a viser connection from a foreign origin."""


@dataclasses.dataclass(frozen=True)
class PageConfig:
    """How the key-capture script behaves in the page."""

    ws_host: str | None = None
    """Host in the URL the page connects to. ``None``: the bridge's host, or the page's own hostname when the
    bridge listens on all interfaces."""
    drive_codes: tuple[str, ...] = KEY_NAMES
    """``KeyboardEvent.code`` values whose held state is sent (and hidden from viser's camera)."""
    event_codes: tuple[str, ...] = tuple(SHORTCUTS)
    """``KeyboardEvent.code`` values forwarded as one-shot events (and hidden from viser)."""
    heartbeat_ms: int = 100
    """Heartbeat period of the page (ms); keep well below :attr:`KeyBridgeConfig.stale_after_s`."""
    show_badge: bool = True
    """Show a small driving / watching / disconnected badge in the page's bottom-left corner."""

    def __post_init__(self) -> None:
        """Validate the fields.

        Raises:
            ValueError: If the heartbeat is not positive or a code is listed as both driving and event key.
        """
        if self.heartbeat_ms <= 0:
            raise ValueError(f"PageConfig.heartbeat_ms must be positive, got {self.heartbeat_ms}")
        both = set(self.drive_codes) & set(self.event_codes)
        if both:
            raise ValueError(f"PageConfig: codes both driving and event keys: {sorted(both)}")


@functools.cache
def _keys_js_source() -> str:
    return _web_source(KEYS_JS_RESOURCE)


def _web_source(resource: tuple[str, str]) -> str:
    package, name = resource
    try:
        return resources.files(package).joinpath(name).read_text(encoding="utf-8")
    except OSError as exc:
        raise RecordError(
            f"cannot read the page script {package}/{name} (is the package data installed?): {exc.strerror or exc}"
        ) from None


def keys_script(token: str, port: int, *, host: str | None, config: PageConfig | None = None) -> str:
    """Build the JavaScript that installs key capture in one page.

    Args:
        token: The page's bridge token.
        port: The bridge's TCP port.
        host: Host for the websocket URL; ``None`` lets the page use its own ``location.hostname``.
        config: Page behaviour; defaults to :class:`PageConfig()`.

    Returns:
        Source for viser's ``RunJavascriptMessage`` (``keys.js`` plus the install call).

    Raises:
        RecordError: If ``keys.js`` cannot be read.
    """
    cfg = config if config is not None else PageConfig()
    url = None
    if host is not None:
        url = f"ws://[{host}]:{port}" if ":" in host else f"ws://{host}:{port}"
    payload = {
        "token": token,
        "url": url,
        "port": port,
        "driveCodes": list(cfg.drive_codes),
        "eventCodes": list(cfg.event_codes),
        "heartbeatMs": cfg.heartbeat_ms,
        "showBadge": cfg.show_badge,
    }
    return f"{_keys_js_source()}\ninstallDemoRlKeys({json.dumps(payload)});\n"


def _run_javascript_message(source: str) -> Message:
    try:
        from viser._messages import RunJavascriptMessage
    except ImportError:
        raise RecordError(
            f"viser {viser.__version__} has no RunJavascriptMessage; demo-rl needs viser=={VISER_VERSION_TESTED}"
        ) from None
    return RunJavascriptMessage(source=source)


def install_loading_notice(server: viser.ViserServer) -> None:
    """Show "Loading the maze…" in every tab from its first messages until ``keys.js`` reports the scene drawn.

    Call it before drawing the scene: the script is kept in the server's message buffer, which viser replays
    to every tab that connects, in order.

    Args:
        server: A running viser server.

    Raises:
        RecordError: If this viser version lacks the message or ``loading.js`` is missing.
    """
    server._websock_server.queue_message(_run_javascript_message(_web_source(LOADING_JS_RESOURCE)))


def run_javascript(client: viser.ClientHandle, source: str) -> None:
    """Run ``source`` in one client's page through viser's private ``RunJavascriptMessage``.

    Args:
        client: The viser client.
        source: A JavaScript function body.

    Raises:
        RecordError: If this viser version lacks the message.
    """
    client._websock_connection.queue_message(_run_javascript_message(source))
    client.flush()


def _connection_origin(connection: Any) -> tuple[bool, str | None]:
    """``(ok, origin)`` of a raw viser websocket connection: ``ok`` false if it has several ``Origin`` headers."""
    request = getattr(connection, "request", None)
    if request is None:
        return False, None
    origins = request.headers.get_all("Origin")
    return len(origins) <= 1, origins[0] if origins else None


class KeyCapturePage:
    """Give every viser client from an allowed origin a bridge token and install ``keys.js`` in its page.

    Tokens are created on client connect and unregistered on disconnect; :meth:`token_for` and
    :meth:`client_id_for` map between viser client ids and tokens. Viser connections whose ``Origin`` the bridge
    refuses (:meth:`KeyBridge.origin_refusal`) are closed before viser handles any of their messages, get no
    token and are logged once (:meth:`refused`).
    """

    def __init__(self, server: viser.ViserServer, bridge: KeyBridge, config: PageConfig | None = None) -> None:
        """Hook into ``server``'s connect/disconnect callbacks (already connected clients get the script too).

        Args:
            server: A running viser server.
            bridge: A started key bridge; its allowed origins also decide which viser connections are kept.
            config: Page behaviour; defaults to :class:`PageConfig()`.

        Raises:
            RecordError: If the bridge is not running, ``keys.js`` is missing, or this viser version does not
                expose its connections (the Origin check would be impossible).
        """
        if viser.__version__ != VISER_VERSION_TESTED:
            warnings.warn(
                f"demo-rl's key capture was tested with viser {VISER_VERSION_TESTED}, "
                f"found {viser.__version__}; run the browser test",
                stacklevel=2,
            )
        self._server = server
        self._bridge = bridge
        self._config = config if config is not None else PageConfig()
        self._port = bridge.port  # raises if the bridge is not running
        _keys_js_source()  # fail early if the script is missing
        if self._config.ws_host is not None:
            self._host: str | None = self._config.ws_host
        else:
            self._host = None if bridge.host in ANY_INTERFACE else bridge.host
        self._lock = threading.Lock()
        self._tokens: dict[int, str] = {}
        self._allowed: set[int] = set()  # viser client ids whose Origin passed
        self._refused: dict[int, str] = {}  # viser client id -> reason, while the connection lasts
        self._refused_total = 0
        self._closed = False
        self._log_refusal = RefusalLog("recording page", logger)
        self._install_origin_guard()
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    # ------------------------------------------------------------------ the Origin check on viser's websocket

    def _install_origin_guard(self) -> None:
        ws_server: Any = getattr(self._server, "_websock_server", None)
        live = getattr(ws_server, "_live_connections", None)
        if not isinstance(live, dict) or not callable(getattr(ws_server, "on_client_connect", None)):
            raise RecordError(
                f"viser {viser.__version__} does not expose its websocket connections, so their Origin cannot be "
                f"checked; demo-rl needs viser=={VISER_VERSION_TESTED}"
            )
        self._live: dict[int, Any] = live
        ws_server.on_client_connect(self._guard)
        ws_server.on_client_disconnect(self._forget)
        loop = getattr(ws_server, "_background_event_loop", None)
        for client_id, connection in list(live.items()):  # connected before the hook existed
            if not self._check(client_id, connection) and loop is not None:
                with contextlib.suppress(RuntimeError):
                    asyncio.run_coroutine_threadsafe(self._close(connection), loop)

    def _check(self, client_id: int, connection: Any) -> bool:
        """Decide on one viser connection (idempotent); log a refusal once."""
        with self._lock:
            if client_id in self._allowed:
                return True
            if client_id in self._refused:
                return False
        ok, origin = _connection_origin(connection) if connection is not None else (False, None)
        if connection is None:
            reason: str | None = "connection not found"
        elif not ok:
            reason = "malformed origin"
        else:
            reason = self._bridge.origin_refusal(origin)
        with self._lock:
            if reason is None:
                self._allowed.add(client_id)
                return True
            self._refused[client_id] = reason
            self._refused_total += 1
        allowed = ", ".join(self._bridge.config.allowed_origins) or "none"
        detail = f" (Origin {origin!r:.80}; the page's: {allowed})" if origin is not None else ""
        self._log_refusal(f"closed viser client {client_id}: {reason}{detail}")
        return False

    async def _guard(self, conn: Any) -> None:
        """viser's low-level connect callback: runs before viser reads the client's first message."""
        client_id = int(conn.client_id)
        connection = self._live.get(client_id)
        if not self._check(client_id, connection) and connection is not None:
            await self._close(connection)

    @staticmethod
    async def _close(connection: Any) -> None:
        with contextlib.suppress(Exception):  # already closing
            await connection.close(CLOSE_POLICY, "origin not allowed")

    def _forget(self, conn: Any) -> None:
        with self._lock:
            self._allowed.discard(int(conn.client_id))
            self._refused.pop(int(conn.client_id), None)

    def allowed(self, client_id: int) -> bool:
        """Whether a viser client's connection came from one of the page's origins.

        Args:
            client_id: ``ClientHandle.client_id``.

        Returns:
            ``True`` if its Origin passed the check; ``False`` if it was refused or is unknown.
        """
        with self._lock:
            return client_id in self._allowed

    def refused(self) -> int:
        """How many viser connections were closed for their Origin since the page was installed."""
        with self._lock:
            return self._refused_total

    # ------------------------------------------------------------------ tokens

    def _on_connect(self, client: viser.ClientHandle) -> None:
        if not self.allowed(client.client_id):
            return  # a foreign page (its connection is being closed) or already gone: no token
        with self._lock:
            if self._closed or client.client_id in self._tokens:
                return
            token = self._bridge.new_token(label=f"viser client {client.client_id}")
            self._tokens[client.client_id] = token
        run_javascript(client, keys_script(token, self._port, host=self._host, config=self._config))

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            token = self._tokens.pop(client.client_id, None)
        if token is not None:
            self._bridge.unregister(token)

    def token_for(self, client_id: int) -> str | None:
        """The bridge token of a viser client.

        Args:
            client_id: ``ClientHandle.client_id``.

        Returns:
            The token, or ``None`` if the client is unknown (not yet connected or gone).
        """
        with self._lock:
            return self._tokens.get(client_id)

    def client_id_for(self, token: str) -> int | None:
        """The viser client id of a bridge token.

        Args:
            token: A token created by this page.

        Returns:
            The client id, or ``None`` if unknown.
        """
        with self._lock:
            for client_id, tok in self._tokens.items():
                if tok == token:
                    return client_id
        return None

    def driver_client_id(self) -> int | None:
        """The viser client id of the tab that currently drives, ``None`` if none does."""
        token = self._bridge.driver
        return None if token is None else self.client_id_for(token)

    def close(self) -> None:
        """Remove the script from all connected pages and unregister their tokens (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            tokens, self._tokens = self._tokens, {}
        clients = self._server.get_clients()
        for client_id, token in tokens.items():
            client = clients.get(client_id)
            if client is not None:
                run_javascript(client, _DISPOSE_JS)
            self._bridge.unregister(token)
