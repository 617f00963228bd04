"""The on-disk cache of references: one JSON file per map content, vehicle and solver version.

The folder is ``$DEMO_RL_CACHE/references`` when ``DEMO_RL_CACHE`` is set, else ``~/.cache/demo-rl/references``
(``$XDG_CACHE_HOME`` honoured). A file that cannot be read is ignored and rebuilt; a folder that cannot be
written only means the reference is not kept.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from demo_rl.reference.model import Reference

CACHE_ENV = "DEMO_RL_CACHE"
"""Environment variable naming the cache root."""


def cache_dir() -> Path:
    """The folder references are kept in."""
    root = os.environ.get(CACHE_ENV)
    if root:
        return Path(root) / "references"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "demo-rl" / "references"


def cache_path(fingerprint: str, vehicle: str, version: str) -> Path:
    """The file of one reference."""
    return cache_dir() / f"{fingerprint}-{vehicle}-{version}.json"


def load_cached(fingerprint: str, vehicle: str, version: str) -> Reference | None:
    """The cached reference, or None (missing or unreadable)."""
    p = cache_path(fingerprint, vehicle, version)
    try:
        return Reference.from_dict(json.loads(p.read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def store(ref: Reference) -> Path | None:
    """Write ``ref`` to the cache (atomically); None if the folder cannot be written."""
    p = cache_path(ref.fingerprint, ref.vehicle, ref.version)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(ref.to_json(), encoding="utf-8")
        tmp.replace(p)
    except OSError:
        return None
    return p
