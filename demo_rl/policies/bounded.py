"""Bounded reading of model zips: every size a hostile zip could inflate is capped before memory is spent.

A zip's central directory declares each entry's decompressed size, and a deflated entry can inflate a
thousandfold (a 5 MB zip held a 1 GiB ``card.json``). Model zips (and ensemble zips) are therefore read only
through :func:`open_zip`, which refuses a zip with too many entries (counted from its end record before the
directory is parsed) or with duplicate names, and :func:`read_entry`, which refuses an entry whose declared
size is over its cap and reads it in chunks, stopping as soon as the bytes actually read pass the cap (a
declared size can lie). The caps are far above what demo-rl writes (its largest shipped card is 4 kB, its
largest ``policy.pth`` 9 MB) and far below what would strain a machine.
"""

from __future__ import annotations

import io
import lzma
import struct
import zipfile
import zlib
from pathlib import Path
from typing import IO

from demo_rl.errors import ModelError

MAX_ZIP_ENTRIES = 64
"""Most entries a model or ensemble zip may hold (an SB3 zip with a card has 7; an ensemble 1 + its members)."""
MAX_CARD_BYTES = 1 << 20
"""Largest ``card.json`` (decompressed), 1 MiB."""
MAX_MANIFEST_BYTES = 1 << 16
"""Largest ``ensemble.json`` (decompressed), 64 kB."""
MAX_WEIGHTS_BYTES = 128 << 20
"""Largest ``policy.pth`` (decompressed), 128 MiB: the parameter budget in float64 (``MAX_PARAMETERS``)."""
MAX_MEMBER_BYTES = 192 << 20
"""Largest member zip of an ensemble, 192 MiB (a member holds its weights, and possibly optimiser moments)."""
MAX_ENSEMBLE_MEMBERS = 32
"""Most members an ensemble may have (each is asked at every step)."""
MAX_JSON_DEPTH = 32
"""Deepest nesting of a card or manifest (demo-rl's cards nest 5 deep, with a recipe's config)."""

ENSEMBLE_MANIFEST = "ensemble.json"
"""The manifest entry that makes a zip an ensemble (:mod:`demo_rl.policies.ensemble`)."""

READ_CHUNK = 1 << 20
"""Bytes read from a zip entry at a time, so that a cap holds within one chunk."""

ZIP_ERRORS: tuple[type[BaseException], ...] = (
    zipfile.BadZipFile,
    zlib.error,
    lzma.LZMAError,
    EOFError,
    OSError,
    RuntimeError,  # an encrypted entry
    NotImplementedError,  # an unsupported compression method
    ValueError,
    struct.error,
    OverflowError,
)
"""What :mod:`zipfile` raises on a damaged or hostile zip."""


def _declared_entries(handle: IO[bytes]) -> int | None:
    """The entry count a zip's end record declares (zip64's when the classic one overflows), or None when no
    end record is found (:mod:`zipfile` then says what is wrong)."""
    handle.seek(0, io.SEEK_END)
    size = handle.tell()
    tail_len = min(size, 22 + 65535)
    handle.seek(size - tail_len)
    tail = handle.read(tail_len)
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or at + 22 > len(tail):
        return None
    count = int.from_bytes(tail[at + 10 : at + 12], "little")
    if count != 0xFFFF or at < 20 or tail[at - 20 : at - 16] != b"PK\x06\x07":
        return count
    offset = int.from_bytes(tail[at - 12 : at - 4], "little")
    if offset + 56 > size:
        return None
    handle.seek(offset)
    record = handle.read(56)
    if record[:4] != b"PK\x06\x06":
        return None
    return int.from_bytes(record[32:40], "little")


def open_zip(source: str | Path | bytes, where: str, *, max_entries: int = MAX_ZIP_ENTRIES) -> zipfile.ZipFile:
    """Open a model or ensemble zip (a path, or its bytes) after checking its structure.

    Raises:
        ModelError: not a zip, over ``max_entries`` entries, or two entries of one name.
    """
    try:
        if isinstance(source, bytes):
            declared = _declared_entries(io.BytesIO(source))
        else:
            with open(source, "rb") as fh:
                declared = _declared_entries(fh)
        if declared is not None and declared > max_entries:
            raise ModelError(f"{where}: the zip declares {declared:,} entries, more than a model has ({max_entries})")
        zf = zipfile.ZipFile(io.BytesIO(source) if isinstance(source, bytes) else source)
    except ModelError:
        raise
    except ZIP_ERRORS as exc:
        raise ModelError(f"{where}: not a model zip ({type(exc).__name__}: {first_line(exc)})") from None
    names = zf.namelist()
    problem = None
    if len(names) > max_entries:
        problem = f"the zip holds {len(names):,} entries, more than a model has ({max_entries})"
    elif len(set(names)) != len(names):
        seen: set[str] = set()
        dup = next(n for n in names if n in seen or seen.add(n))  # type: ignore[func-returns-value]
        problem = f"the zip holds two entries named {dup[:80]!r}"
    if problem is not None:
        zf.close()
        raise ModelError(f"{where}: {problem}")
    return zf


def read_entry(zf: zipfile.ZipFile, name: str, cap: int, where: str) -> bytes:
    """The bytes of entry ``name``, refused unless both its declared and its actual size are at most ``cap``.

    Raises:
        KeyError: no such entry (the caller says what is missing).
        ModelError: over the cap, or an entry that cannot be decompressed.
    """
    info = zf.getinfo(name)
    if info.file_size > cap:
        raise ModelError(f"{where}: {name} declares {info.file_size:,} bytes, over the limit of {cap:,}")
    out = bytearray()
    try:
        with zf.open(info) as fh:
            while True:
                chunk = fh.read(READ_CHUNK)
                if not chunk:
                    break
                out += chunk
                if len(out) > cap:
                    raise ModelError(f"{where}: {name} inflates past {cap:,} bytes, over its limit")
    except ModelError:
        raise
    except ZIP_ERRORS as exc:
        raise ModelError(f"{where}: cannot read {name} ({type(exc).__name__}: {first_line(exc)})") from None
    return bytes(out)


def is_ensemble_zip(path: str | Path, manifest: str) -> bool:
    """Whether ``path`` is a readable zip with an entry named ``manifest``."""
    try:
        with open_zip(path, str(path)) as zf:
            return manifest in zf.namelist()
    except ModelError:
        return False


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name when empty), at most 160 characters."""
    text = str(exc).strip()
    return (text.splitlines()[0] if text else type(exc).__name__)[:160]


__all__: list[str] = [
    "ENSEMBLE_MANIFEST",
    "MAX_CARD_BYTES",
    "MAX_ENSEMBLE_MEMBERS",
    "MAX_JSON_DEPTH",
    "MAX_MANIFEST_BYTES",
    "MAX_MEMBER_BYTES",
    "MAX_WEIGHTS_BYTES",
    "MAX_ZIP_ENTRIES",
    "first_line",
    "is_ensemble_zip",
    "open_zip",
    "read_entry",
]
