"""Run-folder metadata shared by every stage: versions, git SHA, command line, hashes."""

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
    """Installed versions of the packages that shape results."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    import demo_rl

    out["demo-rl"] = demo_rl.__version__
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
    """The current UTC time, ISO 8601."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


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
