"""The wire protocol between the recording page (``demo_rl/record/web/keys.js``) and the key bridge.

JSON text frames. Page → bridge::

    {"type": "keys" | "heartbeat", "token": str, "keys": [code, ...], "seq": int, "t": ms_since_epoch}
    {"type": "event", "token": str, "code": str, "keys": [...], "seq": int, "t": ms_since_epoch}

``keys`` is the full set of held driving keys (``KeyboardEvent.code``), sent on every change and as a
heartbeat; ``seq`` increases with every message of one page; ``t`` is the page clock at sending. Bridge →
page: ``{"type": "role", "role": "driver" | "watcher"}``. Unknown tokens are closed with
:data:`CLOSE_UNKNOWN_TOKEN`, a token that connects again closes its older connection with
:data:`CLOSE_REPLACED`, an unregistered token gets :data:`CLOSE_UNREGISTERED`.

This module also holds the bridge's settings and the snapshots it hands out.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any, Literal

Role = Literal["driver", "watcher", "offline"]
"""``offline``: the token is registered but no page holds a live connection for it."""

CLOSE_UNKNOWN_TOKEN = 4001
CLOSE_REPLACED = 4002
CLOSE_UNREGISTERED = 4003

_MAX_CODE_LEN = 32  # characters of one KeyboardEvent.code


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
    """Messages holding more keys than this are dropped as malformed."""
    start_timeout_s: float = 5.0
    """How long (s) :meth:`KeyBridge.start` waits for the socket to be bound."""

    def __post_init__(self) -> None:
        """Validate the numeric fields.

        Raises:
            ValueError: If a duration is not positive or the port is out of range.
        """
        for name in ("stale_after_s", "handover_after_s", "watchdog_period_s", "hello_timeout_s", "start_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"KeyBridgeConfig.{name} must be a positive number, got {value!r}")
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


def parse_message(raw: str | bytes, max_keys: int) -> dict[str, Any] | None:
    """Decode and validate one page → bridge message.

    Args:
        raw: The websocket frame.
        max_keys: Largest accepted number of held keys.

    Returns:
        The message as a dict with a string ``token``, a list of key codes under ``keys`` (possibly absent),
        an optional int ``seq`` and finite ``t``, and a ``code`` for events; ``None`` if malformed.
    """
    try:
        msg = json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(msg, dict) or not isinstance(msg.get("token"), str):
        return None
    keys = msg.get("keys", [])
    if (
        not isinstance(keys, list)
        or len(keys) > max_keys
        or not all(isinstance(k, str) and 0 < len(k) <= _MAX_CODE_LEN for k in keys)
    ):
        return None
    seq = msg.get("seq")
    if seq is not None and (not isinstance(seq, int) or isinstance(seq, bool)):
        return None
    t = msg.get("t")
    if t is not None and (not isinstance(t, int | float) or isinstance(t, bool) or not math.isfinite(t)):
        return None
    if msg.get("type") == "event":
        code = msg.get("code")
        if not isinstance(code, str) or not 0 < len(code) <= _MAX_CODE_LEN:
            return None
    return msg
