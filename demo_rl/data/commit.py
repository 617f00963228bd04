"""Atomic updates of an HDF5 file: modify a copy, fsync it, rename it over the original.

HDF5 has no journal: a process killed while the library writes its metadata (a fraction of a millisecond per
episode, but it happens) can leave a file that no longer opens, losing every episode in it. :func:`transaction`
avoids that by never modifying the file in place: it reads the file into memory, lets the caller modify that
image with h5py, writes the new image next to the original (``.NAME.PID.partial``) with plain file I/O, flushes
it to disk and atomically renames it over the original. A kill at any moment leaves either the old or the new
complete file (plus, at worst, a stale ``.partial`` copy that :func:`remove_stale_partials` deletes). Writers in
the same directory are serialised with an exclusive ``flock`` on the directory (POSIX), so two writers
appending to one file cannot lose each other's episodes.

A full disk. HDF5 itself must never be the one to find the disk full: a failed write inside the library leaves
objects it can neither flush nor close, the next close fails again, and the process can end in a segmentation
fault (found by ``tests/reliability/test_full_disk.py``: ``demos generate`` under a file-size limit printed its
error, then crashed with SIGSEGV in h5py's deallocators). So the atomic commit builds the image in memory, where
HDF5 cannot fail to write, and only Python writes to the disk; the in-place commit first reserves the room the
episode needs (``posix_fallocate``), so that HDF5 writes only into space that exists (it truncates the file to
its end again when it closes it). Either way a full disk is a clean ``OSError`` before HDF5 writes anything.

The cost is one copy of the file per commit: negligible for recording sessions (megabytes, one commit per
human episode); a generator writing thousands of episodes into one regenerable file can write in place.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Iterator
from pathlib import Path

import h5py

from demo_rl.data.h5io import open_h5, open_h5_image
from demo_rl.runinfo import fsync_path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no directory lock
    fcntl = None  # type: ignore[assignment]


@contextlib.contextmanager
def transaction(path: Path, *, create: bool = False, atomic: bool = True, reserve: int = 0) -> Iterator[h5py.File]:
    """Open ``path`` for modification; the changes become visible all at once when the block exits normally.

    Args:
        path: the HDF5 file (it must exist unless ``create``).
        create: start from an empty file instead of ``path``'s contents.
        atomic: modify an in-memory image of the file and rename its copy over ``path``; if false, modify
            ``path`` in place (faster for large files, but a killed process can damage the file).
        reserve: in place, the bytes the block may add to the file: they are allocated first, so that a full
            disk fails here, before HDF5 writes (see the module docstring).

    Yields:
        the open file (an in-memory image of ``path`` when ``atomic``); it is closed when the block exits.

    Raises:
        DemoFileError: if the file cannot be opened (errors of the block propagate; the original is untouched).
        OSError: if the disk is full (the original is untouched, or, in place, has its earlier contents).
    """
    if not atomic and not create:
        size = path.stat().st_size
        _allocate(path, size, reserve)
        with open_h5(path, "a") as f:  # HDF5 truncates the file to its end again when it closes it
            yield f
            f.flush()
        return
    with contextlib.ExitStack() as stack:
        if atomic:
            stack.enter_context(_directory_lock(path.parent))
        tmp = partial_path(path) if atomic else path
        try:
            image = io.BytesIO() if create else io.BytesIO(path.read_bytes())
            with open_h5_image(image, "w" if create else "a", str(path)) as f:
                yield f
            with open(tmp, "wb") as out:  # the only write to the disk, by Python: a full disk is an OSError
                out.write(image.getbuffer())
            fsync_path(tmp)
            if atomic:
                os.replace(tmp, path)
                fsync_path(path.parent)
        except BaseException:
            if atomic or create:  # a working copy, or a file whose creation failed
                tmp.unlink(missing_ok=True)
            raise


def _allocate(path: Path, size: int, extra: int) -> None:
    """Make ``path`` (``size`` bytes) ``extra`` bytes longer with allocated zeros, or restore it and raise OSError."""
    if extra <= 0:
        return
    fd = os.open(path, os.O_RDWR)
    try:
        os.posix_fallocate(fd, size, extra)
    except OSError:
        os.ftruncate(fd, size)
        raise
    finally:
        os.close(fd)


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


__all__ = ["partial_path", "remove_stale_partials", "transaction"]
