"""Provenance shared by every stage (run folders and demo files): versions, time, git SHA, command line, hashes."""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata
import json
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

PACKAGES = ("numpy", "torch", "gymnasium", "stable-baselines3", "imitation", "pymunk", "numba", "h5py", "viser")


def package_versions() -> dict[str, str]:
    """Installed versions of Python, demo-rl and :data:`PACKAGES` (those not installed are skipped)."""
    import demo_rl

    out = {"python": platform.python_version(), "demo-rl": demo_rl.__version__}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return out


def git_sha() -> str | None:
    """The commit of the demo-rl checkout, if it is one."""
    root = Path(__file__).resolve().parent.parent
    try:
        r = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout.strip() or None if r.returncode == 0 else None


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def utc_now() -> str:
    """The current UTC time as ISO 8601 with second resolution, e.g. ``2025-01-31T12:00:00Z``."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def run_metadata(**extra: Any) -> dict[str, Any]:
    """Versions, git SHA, command line and time, plus ``extra``."""
    return {
        "created_utc": utc_now(),
        "command": sys.argv,
        "git_sha": git_sha(),
        "versions": package_versions(),
        **extra,
    }


def write_json(path: str | Path, data: Any) -> Path:
    """Write JSON atomically (write to a temporary file, then rename)."""
    p = Path(path)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=str) + "\n", encoding="utf-8")
    tmp.replace(p)
    return p
