"""The wire protocol between the recording page (``demo_rl/record/web/keys.js``) and the key bridge.

JSON text frames. Page → bridge::

    {"type": "keys" | "heartbeat", "token": str, "keys": [code, ...], "seq": int, "t": ms_since_epoch}
    {"type": "event", "token": str, "code": str, "keys": [...], "seq": int, "t": ms_since_epoch}

``keys`` is the full set of held driving keys (``KeyboardEvent.code``), sent on every change and as a
heartbeat; ``seq`` increases with every message of one page; ``t`` is the page clock at sending. Bridge →
page: ``{"type": "role", "role": "driver" | "watcher"}``.

Who may connect: the websocket handshake must carry an ``Origin`` header naming one of the page's own origins
(:attr:`KeyBridgeConfig.allowed_origins`, see :func:`page_origins`), else it is refused with HTTP 403 before
any frame is read. The first frame must name a registered token: a missing or unknown token is closed with
:data:`CLOSE_UNKNOWN_TOKEN`. After that, a malformed frame closes the connection with :data:`CLOSE_MALFORMED`,
a frame larger than :attr:`KeyBridgeConfig.max_message_bytes` with 1009 (websockets' own "message too big"), and
frames beyond :attr:`KeyBridgeConfig.max_messages_per_s` are dropped unread and counted. A token that connects
again closes its older connection with :data:`CLOSE_REPLACED`, an unregistered token gets
:data:`CLOSE_UNREGISTERED`.

This module also holds the bridge's settings, the origin helpers and the snapshots the bridge hands out.
"""

from __future__ import annotations

import dataclasses
import math
import urllib.parse
from collections.abc import Iterable
from typing import Any, Literal

from demo_rl.jsonsafe import JSONLimitError, loads_bounded

Role = Literal["driver", "watcher", "offline"]
"""``offline``: the token is registered but no page holds a live connection for it."""

CLOSE_UNKNOWN_TOKEN = 4001
CLOSE_REPLACED = 4002
CLOSE_UNREGISTERED = 4003
CLOSE_MALFORMED = 4004
CLOSE_SILENT = 4005
"""No first frame within ``hello_timeout_s``: unlike the other 400x codes the page reconnects (a tab starved by a
busy machine sends its token late; a wrong token is refused with :data:`CLOSE_UNKNOWN_TOKEN` for good)."""

LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})
"""Host names of the loopback interface; a page on one of them is also reached under the others."""
ANY_INTERFACE = frozenset({"", "0.0.0.0", "::"})
"""Bind addresses meaning "every interface"."""

_MAX_CODE_LEN = 32  # characters of one KeyboardEvent.code
MAX_FRAME_DEPTH = 4
"""Deepest JSON nesting of a page frame (the page's are an object holding a list: 2)."""
MAX_FRAME_BYTES = 1 << 16
"""Largest frame :func:`decode_message` parses (the bridge closes the connection on frames past its own, smaller
``max_message_bytes`` before they reach it)."""
_DEFAULT_PORTS = {"http": 80, "https": 443}


class ProtocolError(ValueError):
    """A frame that does not follow the page protocol; the message says what is wrong with it."""


def normalize_origin(origin: str) -> str:
    """The canonical form of a web origin, as browsers serialise it in the ``Origin`` header.

    Scheme and host are lower-cased, a default port (80 for http, 443 for https) is dropped, IPv6 hosts are
    bracketed: ``"HTTP://LocalHost:80/"`` becomes ``"http://localhost"``.

    Args:
        origin: ``scheme://host[:port]`` with scheme ``http`` or ``https`` (a trailing ``/`` is allowed).

    Returns:
        The normalised origin.

    Raises:
        ValueError: If ``origin`` is not of that form (e.g. ``null``, a path, a user name or a bad port).
    """
    text = origin.strip()
    try:
        parts = urllib.parse.urlsplit(text)
        port = parts.port
    except ValueError:
        raise ValueError(f"not an origin (scheme://host[:port]): {origin!r}") from None
    host = parts.hostname
    if (
        parts.scheme not in _DEFAULT_PORTS
        or not host
        or parts.path not in ("", "/")
        or parts.query
        or parts.fragment
        or "@" in parts.netloc
    ):
        raise ValueError(f"not an origin (scheme://host[:port]): {origin!r}")
    netloc = f"[{host}]" if ":" in host else host
    if port is not None and port != _DEFAULT_PORTS[parts.scheme]:
        netloc += f":{port}"
    return f"{parts.scheme}://{netloc}"


def page_origins(host: str, port: int, extra: Iterable[str] = ()) -> tuple[str, ...]:
    """The origins a page served over http on ``host:port`` is opened under, plus ``extra``.

    A page on the loopback interface (or on every interface) is reachable as ``127.0.0.1``, ``localhost`` and
    ``[::1]``; a page on a named host or address only under that name. Any other name the user types (another
    address of the machine, a reverse proxy's ``https://`` origin) must be given in ``extra``.

    Args:
        host: The interface the page is served on (``RecorderConfig.host``).
        port: The page's TCP port.
        extra: More origins to allow (``scheme://host[:port]``).

    Returns:
        Normalised origins, without duplicates, in a stable order.

    Raises:
        ValueError: If an ``extra`` entry is not an origin.
    """
    bare = host.strip().strip("[]").lower()
    hosts = sorted(LOOPBACK_HOSTS) if bare in LOOPBACK_HOSTS | ANY_INTERFACE else [bare]
    out: list[str] = []
    for name in hosts:
        netloc = f"[{name}]" if ":" in name else name
        out.append(normalize_origin(f"http://{netloc}:{port}"))
    out.extend(normalize_origin(o) for o in extra)
    return tuple(dict.fromkeys(out))


@dataclasses.dataclass(frozen=True)
class KeyBridgeConfig:
    """Settings of a :class:`KeyBridge`."""

    host: str = "127.0.0.1"
    """Interface to bind; keep the loopback default unless the page is opened from another machine."""
    port: int = 0
    """TCP port; 0 picks a free ephemeral port (read it back from :attr:`KeyBridge.port`)."""
    stale_after_s: float = 0.5
    """A client silent for longer than this (s) has its keys released and cannot take the driver role."""
    handover_after_s: float = 3.0
    """A driver silent for longer than this (s) loses the role to a live client, if there is one. Longer than
    :attr:`stale_after_s`, so that a page too busy rendering to send its heartbeats on time has its keys
    released at once but keeps control; a closed tab hands the role on at once regardless."""
    watchdog_period_s: float = 0.05
    """How often (s) the server checks for stale clients and re-arbitrates the driver role."""
    hello_timeout_s: float = 5.0
    """A connection must send its first (token-bearing) message within this time (s)."""
    accept_unknown_tokens: bool = False
    """Register unknown tokens on first contact instead of rejecting them (for tests and tools)."""
    max_keys: int = 16
    """Messages holding more keys than this are malformed (and close the connection)."""
    start_timeout_s: float = 5.0
    """How long (s) :meth:`KeyBridge.start` waits for the socket to be bound."""
    allowed_origins: tuple[str, ...] = ()
    """Origins (``scheme://host[:port]``) of the pages that may connect: the viser page's own (see
    :func:`page_origins`). A handshake whose ``Origin`` header names another origin is refused with HTTP 403 and
    logged. Empty: every handshake that carries an ``Origin`` is refused. Normalised on creation."""
    allow_missing_origin: bool = False
    """Accept handshakes without an ``Origin`` header. Browsers always send one, so only non-browser clients
    (tests, tools) need this; such clients still need a registered token."""
    max_message_bytes: int = 2048
    """Largest frame accepted (bytes; a page frame is about 150). A larger one closes its connection (1009)."""
    max_messages_per_s: float = 100.0
    """Sustained message rate allowed per connection (the page sends 10 heartbeats a second plus one message
    per key change); frames beyond it are dropped without being parsed, and counted."""
    message_burst: int = 50
    """Messages a connection may send at once above :attr:`max_messages_per_s` (the token bucket's size)."""

    def __post_init__(self) -> None:
        """Validate the numeric fields and normalise the origins.

        Raises:
            ValueError: If a duration or limit is not positive, the port is out of range or an allowed origin is
                not ``scheme://host[:port]``.
        """
        for name in (
            "stale_after_s",
            "handover_after_s",
            "watchdog_period_s",
            "hello_timeout_s",
            "start_timeout_s",
            "max_messages_per_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"KeyBridgeConfig.{name} must be a positive number, got {value!r}")
        if self.max_message_bytes < 256:
            raise ValueError(f"KeyBridgeConfig.max_message_bytes must be at least 256, got {self.max_message_bytes}")
        if self.message_burst < 1:
            raise ValueError(f"KeyBridgeConfig.message_burst must be at least 1, got {self.message_burst}")
        try:
            origins = tuple(dict.fromkeys(normalize_origin(o) for o in self.allowed_origins))
        except ValueError as exc:
            raise ValueError(f"KeyBridgeConfig.allowed_origins: {exc}") from None
        object.__setattr__(self, "allowed_origins", origins)
        if self.handover_after_s < self.stale_after_s:
            raise ValueError(
                f"KeyBridgeConfig.handover_after_s ({self.handover_after_s}) must be at least "
                f"stale_after_s ({self.stale_after_s})"
            )
        if not 0 <= self.port <= 65535:
            raise ValueError(f"KeyBridgeConfig.port must be in [0, 65535], got {self.port}")


@dataclasses.dataclass(frozen=True)
class KeyEvent:
    """A one-shot shortcut key pressed in the driver's page (e.g. ``KeyR`` = start/stop recording)."""

    token: str
    """Token of the page that sent it (always the driver at the time it arrived)."""
    code: str
    """``KeyboardEvent.code`` of the key."""
    seq: int
    """The page's message sequence number."""
    client_time_ms: float
    """Page clock when the key was pressed (ms since the Unix epoch)."""
    received_at: float
    """Bridge wall clock when it arrived (``time.time()``, s)."""


@dataclasses.dataclass(frozen=True)
class ClientInfo:
    """A snapshot of one registered client."""

    token: str
    """The client's token."""
    label: str | None
    """Free-form label given at registration (e.g. the viser client id)."""
    role: Role
    """``driver``, ``watcher`` or ``offline``."""
    keys: frozenset[str]
    """Held keys as the bridge sees them (empty when stale or offline)."""
    last_seen_age_s: float | None
    """Seconds since the last message, ``None`` if the client never sent one."""
    latency_ms: float | None
    """Page-to-bridge delay of the last key change (wall clocks; meaningful on one machine)."""
    messages: int = 0
    """Messages of this client applied (duplicates and out-of-order ones included)."""
    dropped: int = 0
    """Messages of this client dropped unread for exceeding :attr:`KeyBridgeConfig.max_messages_per_s`."""


@dataclasses.dataclass(frozen=True)
class BridgeStats:
    """What the bridge accepted and refused since it started."""

    connections: int
    """Connections that presented a registered token from an allowed origin."""
    refused: dict[str, int]
    """Refused or closed connections by reason (``foreign origin``, ``missing origin``, ``missing token``,
    ``unknown token``, ``malformed frame``, ``frame too large``, ...)."""
    messages: int
    """Messages applied (from accepted connections)."""
    dropped: int
    """Messages dropped unread for exceeding a connection's rate limit."""

    @property
    def refused_total(self) -> int:
        """All refused or closed connections."""
        return sum(self.refused.values())


def decode_message(raw: str | bytes, max_keys: int) -> dict[str, Any]:
    """Decode and validate one page → bridge message.

    Args:
        raw: The websocket frame.
        max_keys: Largest accepted number of held keys.

    Returns:
        The message as a dict with a string ``token``, a list of key codes under ``keys`` (possibly absent),
        an optional int ``seq`` and finite ``t``, and a ``code`` for events.

    Raises:
        ProtocolError: If the frame is malformed; the message names what is wrong (never echoes the frame).
    """
    if not isinstance(raw, str | bytes):
        raise ProtocolError("not a text frame")
    try:
        msg = loads_bounded(raw, max_depth=MAX_FRAME_DEPTH, max_bytes=MAX_FRAME_BYTES)
    except JSONLimitError as exc:  # e.g. 2,000 bytes of nested brackets, which json.loads recurses into
        raise ProtocolError(str(exc)) from None
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise ProtocolError("not JSON") from None
    if not isinstance(msg, dict):
        raise ProtocolError("not a JSON object")
    if not isinstance(msg.get("token"), str) or not msg["token"]:
        raise ProtocolError("no token")
    keys = msg.get("keys", [])
    if (
        not isinstance(keys, list)
        or len(keys) > max_keys
        or not all(isinstance(k, str) and 0 < len(k) <= _MAX_CODE_LEN for k in keys)
    ):
        raise ProtocolError("bad keys")
    seq = msg.get("seq")
    if seq is not None and (not isinstance(seq, int) or isinstance(seq, bool)):
        raise ProtocolError("bad seq")
    t = msg.get("t")
    if t is not None and (not isinstance(t, int | float) or isinstance(t, bool) or not math.isfinite(t)):
        raise ProtocolError("bad t")
    if msg.get("type") == "event":
        code = msg.get("code")
        if not isinstance(code, str) or not 0 < len(code) <= _MAX_CODE_LEN:
            raise ProtocolError("bad event code")
    return msg


def parse_message(raw: str | bytes, max_keys: int) -> dict[str, Any] | None:
    """Like :func:`decode_message`, but ``None`` for a malformed frame.

    Args:
        raw: The websocket frame.
        max_keys: Largest accepted number of held keys.

    Returns:
        The message, or ``None`` if malformed.
    """
    try:
        return decode_message(raw, max_keys)
    except ProtocolError:
        return None
