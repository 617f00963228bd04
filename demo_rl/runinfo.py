"""Provenance shared by every stage (run folders and demo files): versions, time, git SHA, command line, hashes;
and the atomic writes of run files (:func:`atomic_output`, :func:`write_json`)."""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from demo_rl.errors import OutputError

DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT})
"""``errno`` values of a write that found no room: a full disk, a file-size limit (``ulimit -f``), a quota."""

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


def disk_full_errno(exc: BaseException) -> int | None:
    """The :data:`DISK_FULL_ERRNOS` code of ``exc`` or of an exception it was raised from or while handling
    (HDF5 reports the failed write, then a failure to close), or None if it is not a write that found no room."""
    seen: list[BaseException] = []
    e: BaseException | None = exc
    while e is not None and not any(e is s for s in seen):
        if isinstance(e, OSError) and e.errno in DISK_FULL_ERRNOS:
            return int(e.errno)
        seen.append(e)
        e = e.__cause__ or e.__context__
    return None


def is_disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` is a write that found no room (:func:`disk_full_errno`): a full disk, a file-size limit."""
    return disk_full_errno(exc) is not None


def output_error(path: str | Path, exc: BaseException, kept: str) -> OutputError:
    """The one-line error of a failed write of ``path``: ``no space left writing PATH (reason); KEPT`` for a full
    disk or a file-size limit, ``cannot write PATH (reason); KEPT`` otherwise."""
    code = disk_full_errno(exc)
    if code is not None:
        return OutputError(f"no space left writing {path} ({os.strerror(code)}); {kept}")
    reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else " ".join(str(exc).split())[:300]
    return OutputError(f"cannot write {path} ({reason or type(exc).__name__}); {kept}")


def fsync_path(path: str | Path) -> None:
    """Flush a file or a directory to disk (so a rename survives a power loss, not only a killed process)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. directories cannot be opened on Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems cannot fsync a directory
        pass
    finally:
        os.close(fd)


def temporary_path(path: str | Path, pid: int | None = None) -> Path:
    """The working copy of ``path`` that :func:`atomic_output` writes: ``.STEM.PID.tmpSUFFIX`` next to it (the
    suffix is kept, because some writers, e.g. SB3's ``save``, add their own otherwise)."""
    p = Path(path)
    return p.with_name(f".{p.stem}.{os.getpid() if pid is None else pid}.tmp{p.suffix}")


def remove_temporaries(folder: str | Path) -> int:
    """Delete the working copies that killed processes left in ``folder``; return how many."""
    removed = 0
    for tmp in Path(folder).glob(".*.*.tmp*"):
        with contextlib.suppress(OSError):
            tmp.unlink()
            removed += 1
    return removed


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Write ``path`` all at once: yields a temporary path next to it for the caller to write; when the block
    exits normally the file is fsynced and renamed over ``path`` (then the folder is fsynced). A process killed at
    any moment leaves the old ``path`` or the new one, never a part; if the block raises (a full disk), the
    temporary file is removed and ``path`` is untouched."""
    p = Path(path)
    tmp = temporary_path(p)
    try:
        yield tmp
        fsync_path(tmp)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    fsync_path(p.parent)


def write_json(path: str | Path, data: Any) -> Path:
    """Write JSON atomically (:func:`atomic_output`: a temporary file, fsynced, renamed over ``path``)."""
    p = Path(path)
    text = json.dumps(data, indent=1, default=str) + "\n"
    with atomic_output(p) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return p
