"""How the key bridge handles one websocket connection: the handshake's Origin check, the first frame's token,
the per-connection rate limit, malformed and oversized frames, and the refusal log.

:class:`BridgeConnections` is the part of :class:`~demo_rl.record.keybridge.KeyBridge` that runs on the server's
asyncio loop; the registry, the roles and the public API stay in :mod:`demo_rl.record.keybridge`.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import http
import logging
import threading
from typing import Any

from websockets.asyncio.server import ServerConnection
from websockets.exceptions import ConnectionClosed
from websockets.frames import CloseCode
from websockets.http11 import Request, Response

from demo_rl.record.guard import Bucket, RefusalLog, peer_address, quoted
from demo_rl.record.keyproto import (
    CLOSE_MALFORMED,
    CLOSE_REPLACED,
    CLOSE_SILENT,
    CLOSE_UNKNOWN_TOKEN,
    KeyBridgeConfig,
    ProtocolError,
    decode_message,
)

logger = logging.getLogger("demo_rl.record.keybridge")

_MALFORMED_CLOSE_CODES = frozenset({CloseCode.PROTOCOL_ERROR, CloseCode.INVALID_DATA, CloseCode.UNSUPPORTED_DATA})


class BridgeConnections:
    """Connection handling of the key bridge (a mixin of :class:`~demo_rl.record.keybridge.KeyBridge`, which
    sets these attributes and provides the registry methods used here)."""

    _config: KeyBridgeConfig
    _lock: threading.RLock
    _clients: dict[str, Any]
    _refused: collections.Counter[str]
    _dropped: int
    _log_refusal: RefusalLog

    def origin_refusal(self, origin: str | None) -> str | None:  # provided by KeyBridge
        raise NotImplementedError

    def _attach(self, token: str, ws: ServerConnection) -> tuple[bool, ServerConnection | None]:
        raise NotImplementedError

    def _detach(self, token: str, ws: ServerConnection) -> None:
        raise NotImplementedError

    def _apply(self, token: str, msg: dict[str, Any]) -> None:
        raise NotImplementedError

    async def _announce_roles(self) -> None:
        raise NotImplementedError

    def _refuse(self, peer: str, reason: str, detail: str = "", who: str | None = None) -> None:
        """Count and log one refused or closed connection."""
        with self._lock:
            self._refused[reason] += 1
        subject = f"{who} ({peer})" if who else peer
        self._log_refusal(f"refused {subject}: {reason}" + (f" ({detail})" if detail else ""))

    def _check_handshake(self, connection: ServerConnection, request: Request) -> Response | None:
        """Refuse (HTTP 403) a handshake without one of the page's origins, before any frame is read."""
        origins = request.headers.get_all("Origin")
        origin = origins[0] if len(origins) == 1 else None
        reason = "malformed origin" if len(origins) > 1 else self.origin_refusal(origin)
        if reason is None:
            return None
        allowed = ", ".join(self._config.allowed_origins) or "none"
        detail = f"Origin {quoted(origin)}; the page's: {allowed}" if origin is not None else ""
        self._refuse(peer_address(connection), reason, detail)
        return connection.respond(http.HTTPStatus.FORBIDDEN, f"{reason}\n")

    def _closed_by_error(self, exc: ConnectionClosed, peer: str, who: str | None = None) -> None:
        """Log a connection the websocket layer closed for a bad frame (too large, invalid)."""
        sent = exc.sent
        if sent is None:
            return
        if sent.code == CloseCode.MESSAGE_TOO_BIG:
            self._refuse(peer, "frame too large", f"limit {self._config.max_message_bytes} bytes", who)
        elif sent.code in _MALFORMED_CLOSE_CODES:
            self._refuse(peer, "malformed frame", sent.reason or f"close code {sent.code}", who)

    def _count_dropped(self, token: str) -> int:
        with self._lock:
            self._dropped += 1
            client = self._clients.get(token)
            if client is None:
                return 0
            client.dropped += 1
            return client.dropped

    async def _handle(self, ws: ServerConnection) -> None:
        cfg = self._config
        peer = peer_address(ws)
        try:
            first = await asyncio.wait_for(ws.recv(), timeout=cfg.hello_timeout_s)
        except TimeoutError:
            self._refuse(peer, "missing token", f"no first frame within {cfg.hello_timeout_s:g} s")
            await ws.close(CLOSE_SILENT, "no first frame")
            return
        except ConnectionClosed as exc:
            self._closed_by_error(exc, peer)
            return
        try:
            msg = decode_message(first, cfg.max_keys)
        except ProtocolError as exc:
            reason = "missing token" if str(exc) == "no token" else "malformed frame"
            self._refuse(peer, reason, f"first frame: {exc}")
            await ws.close(CLOSE_UNKNOWN_TOKEN, reason)
            return
        token: str = msg["token"]
        ok, old = self._attach(token, ws)
        if not ok:
            self._refuse(peer, "unknown token")
            await ws.close(CLOSE_UNKNOWN_TOKEN, "unknown token")
            return
        with self._lock:
            client = self._clients.get(token)
            who = (client.label if client is not None else None) or "a page"
        if old is not None:
            with contextlib.suppress(ConnectionClosed):
                await old.close(CLOSE_REPLACED, "replaced by a newer connection")
        bucket = Bucket(cfg.max_messages_per_s, cfg.message_burst)
        dropped = 0
        try:
            self._apply(token, msg)
            await self._announce_roles()
            async for raw in ws:
                if not bucket.take():  # over the rate: drop unread
                    dropped += 1
                    if self._count_dropped(token) == 1:
                        logger.warning(
                            "key bridge: %s (%s) sends more than %g messages/s; dropping the excess",
                            who,
                            peer,
                            cfg.max_messages_per_s,
                        )
                    continue
                try:
                    msg = decode_message(raw, cfg.max_keys)
                    if msg["token"] != token:
                        raise ProtocolError("another token")
                except ProtocolError as exc:
                    self._refuse(peer, "malformed frame", str(exc), who)
                    await ws.close(CLOSE_MALFORMED, "malformed frame")
                    break
                self._apply(token, msg)
                await self._announce_roles()
        except ConnectionClosed as exc:
            self._closed_by_error(exc, peer, who)
        finally:
            if dropped:
                logger.warning(
                    "key bridge: %s (%s) closed; %d message(s) over the rate were dropped", who, peer, dropped
                )
            self._detach(token, ws)
            await self._announce_roles()
