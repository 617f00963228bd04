"""Install the key-capture script (``keys.js``) into every page of a running viser server, and the loading notice.

viser 1.1.1 has no public way to run a script in the page: ``gui.add_html`` sets ``innerHTML``, which never
executes ``<script>`` tags. What works is viser's own private ``RunJavascriptMessage`` (``viser._messages``),
which the client evaluates with ``new Function(source)()`` -- viser uses it to ship ``plotly.min.js``. It is
sent to one client through that client's connection, so every tab gets its own token. This is private API:
viser is pinned to 1.1.1 and ``tests/record/test_keybridge_browser.py`` checks it in a real browser.

:func:`install_loading_notice` broadcasts ``loading.js`` the same way (through the server's message buffer, so
viser replays it to every tab that connects later, ahead of the scene drawn after it): a "Loading the maze…"
notice that ``keys.js`` takes down once the scene has been drawn.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import threading
import warnings
from importlib import resources
from typing import TYPE_CHECKING

import viser

from demo_rl.errors import RecordError
from demo_rl.record.keybridge import KeyBridge
from demo_rl.record.keymap import KEY_NAMES, SHORTCUTS

if TYPE_CHECKING:
    from viser._messages import Message

VISER_VERSION_TESTED = "1.1.1"
"""The viser version whose private script-injection message this module was checked against."""

KEYS_JS_RESOURCE = ("demo_rl.record", "web/keys.js")
"""The page script, as package data: ``(package, path inside it)`` for :mod:`importlib.resources`."""
LOADING_JS_RESOURCE = ("demo_rl.record", "web/loading.js")
"""The loading notice's script, as package data."""

_DISPOSE_JS = "if (window.__demoRlKeys) { window.__demoRlKeys.dispose(); }"
_ANY_INTERFACE = frozenset({"", "0.0.0.0", "::"})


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


class KeyCapturePage:
    """Give every viser client a bridge token and install ``keys.js`` in its page.

    Tokens are created on client connect and unregistered on disconnect; :meth:`token_for` and
    :meth:`client_id_for` map between viser client ids and tokens.
    """

    def __init__(self, server: viser.ViserServer, bridge: KeyBridge, config: PageConfig | None = None) -> None:
        """Hook into ``server``'s connect/disconnect callbacks (already connected clients get the script too).

        Args:
            server: A running viser server.
            bridge: A started key bridge.
            config: Page behaviour; defaults to :class:`PageConfig()`.

        Raises:
            RecordError: If the bridge is not running or ``keys.js`` is missing.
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
            self._host = None if bridge.host in _ANY_INTERFACE else bridge.host
        self._lock = threading.Lock()
        self._tokens: dict[int, str] = {}
        self._closed = False
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    def _on_connect(self, client: viser.ClientHandle) -> None:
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
