"""The key bridge's guards against hostile connections: the Origin check, a per-connection rate limit and a log
that cannot be flooded (used by :mod:`demo_rl.record.keybridge` and the page's viser guard)."""

from __future__ import annotations

import logging
import threading
import time

from websockets.asyncio.server import ServerConnection

from demo_rl.record.keyproto import normalize_origin

logger = logging.getLogger("demo_rl.record.keybridge")


def origin_refusal(origin: str | None, allowed: tuple[str, ...], *, allow_missing: bool = False) -> str | None:
    """Why a connection with ``origin`` must be refused, or ``None`` if it comes from an allowed page.

    Args:
        origin: The ``Origin`` header of the handshake, ``None`` if absent.
        allowed: Normalised allowed origins (:func:`~demo_rl.record.keyproto.normalize_origin`).
        allow_missing: Accept a handshake without an ``Origin`` header.

    Returns:
        ``"missing origin"``, ``"malformed origin"``, ``"foreign origin"`` or ``None``.
    """
    if origin is None:
        return None if allow_missing else "missing origin"
    try:
        normalized = normalize_origin(origin)
    except ValueError:
        return "malformed origin"
    return None if normalized in allowed else "foreign origin"


class RefusalLog:
    """Log refused connections one line each, but at most ``limit`` lines per ``period_s``; then count them.

    A flood of refused connections would otherwise flood the log; the count of the lines left out is logged
    with the next line after the period.
    """

    def __init__(self, name: str, log: logging.Logger | None = None, limit: int = 20, period_s: float = 10.0) -> None:
        """Create the log.

        Args:
            name: Prefix of every line (``"key bridge"``).
            log: Where the lines go (warning level); this module's logger by default.
            limit: Lines logged per period.
            period_s: Length of a period (s).
        """
        self._name = name
        self._log = log if log is not None else logger
        self._limit = limit
        self._period_s = period_s
        self._lock = threading.Lock()
        self._start = time.monotonic()
        self._logged = 0
        self._suppressed = 0

    def __call__(self, text: str) -> None:
        """Log one refusal (thread-safe).

        Args:
            text: What was refused and why.
        """
        with self._lock:
            now = time.monotonic()
            if now - self._start >= self._period_s:
                if self._suppressed:
                    self._log.warning(
                        "%s: %d more refusal(s) not logged in the last %.0f s",
                        self._name,
                        self._suppressed,
                        now - self._start,
                    )
                self._start, self._logged, self._suppressed = now, 0, 0
            if self._logged >= self._limit:
                self._suppressed += 1
                return
            self._logged += 1
        self._log.warning("%s: %s", self._name, text)


class Bucket:
    """A token bucket: ``rate`` messages per second sustained, ``burst`` at once."""

    __slots__ = ("_burst", "_rate", "_t", "_tokens")

    def __init__(self, rate: float, burst: int) -> None:
        self._rate = rate
        self._burst = float(burst)
        self._tokens = float(burst)
        self._t = time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self._tokens = min(self._burst, self._tokens + (now - self._t) * self._rate)
        self._t = now
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True


def peer_address(ws: ServerConnection) -> str:
    try:
        address = ws.remote_address
    except Exception:  # the transport may already be gone
        return "?"
    if isinstance(address, tuple) and len(address) >= 2:
        host, port = address[0], address[1]
        return f"[{host}]:{port}" if ":" in str(host) else f"{host}:{port}"
    return str(address)


def quoted(text: str, limit: int = 80) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "…")


__all__ = ["Bucket", "RefusalLog", "origin_refusal", "peer_address", "quoted"]
