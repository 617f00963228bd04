"""Atomic updates of an HDF5 file: modify a copy, fsync it, rename it over the original.

HDF5 has no journal: a process killed while the library writes its metadata (a fraction of a millisecond per
episode, but it happens) can leave a file that no longer opens, losing every episode in it. :func:`transaction`
avoids that by never modifying the file in place: it copies the file next to itself (``.NAME.PID.partial``),
lets the caller modify the copy, flushes it to disk and atomically renames it over the original. A kill at
any moment leaves either the old or the new complete file (plus, at worst, a stale ``.partial`` copy that
:func:`remove_stale_partials` deletes). Writers in the same directory are serialised with an exclusive
``flock`` on the directory (POSIX), so two writers appending to one file cannot lose each other's episodes.

The cost is one copy of the file per commit: negligible for recording sessions (megabytes, one commit per
human episode); a generator writing thousands of episodes into one regenerable file can write in place.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import h5py

from demo_rl.data.h5io import open_h5

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no directory lock
    fcntl = None  # type: ignore[assignment]


@contextlib.contextmanager
def transaction(path: Path, *, create: bool = False, atomic: bool = True) -> Iterator[h5py.File]:
    """Open ``path`` for modification; the changes become visible all at once when the block exits normally.

    Args:
        path: the HDF5 file (it must exist unless ``create``).
        create: start from an empty file instead of a copy of ``path``.
        atomic: modify a copy and rename it over ``path``; if false, modify ``path`` in place (faster for
            large files, but a killed process can damage the file).

    Yields:
        the open file (a copy of ``path`` when ``atomic``); it is closed when the block exits.

    Raises:
        DemoFileError: if the file cannot be opened (errors of the block propagate; the original is untouched).
    """
    if not atomic:
        with open_h5(path, "w" if create else "a") as f:
            yield f
            f.flush()
        return
    with _directory_lock(path.parent):
        tmp = partial_path(path)
        try:
            if not create:
                shutil.copyfile(path, tmp)
            with open_h5(tmp, "w" if create else "a") as f:
                yield f
            _fsync(tmp)
            os.replace(tmp, path)
            _fsync(path.parent)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


def partial_path(path: Path, pid: int | None = None) -> Path:
    """The name of the working copy of ``path`` used by process ``pid`` (default: this process)."""
    return path.with_name(f".{path.name}.{os.getpid() if pid is None else pid}.partial")


def remove_stale_partials(path: Path) -> int:
    """Delete working copies of ``path`` left by killed processes; return how many were removed.

    Runs under the directory lock, so no transaction is in progress and every working copy is stale.
    """
    removed = 0
    with _directory_lock(path.parent):
        for tmp in path.parent.glob(f".{path.name}.*.partial"):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
                removed += 1
    return removed


@contextlib.contextmanager
def _directory_lock(directory: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``directory`` (a no-op where ``fcntl`` is unavailable)."""
    if fcntl is None:  # pragma: no cover
        yield
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def _fsync(path: Path) -> None:
    """Flush a file or directory to disk (so the rename survives a power loss, not only a kill)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. directories cannot be opened on Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems do not support fsync on directories
        pass
    finally:
        os.close(fd)


__all__ = ["partial_path", "remove_stale_partials", "transaction"]
