"""Low-level HDF5 I/O of demo files: opening with one-line errors, writing and reading episode groups.

The on-disk layout (Minari's, plus demo-rl's metadata) is described in :mod:`demo_rl.data`. An episode group
is written completely and only then marked with the attribute ``complete = True``; readers skip groups without
it, so an interrupted write never shows up as a half episode.
"""

from __future__ import annotations

import io
import mmap
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from demo_rl.data.episode import Episode, episode_problem
from demo_rl.data.schema import DemoMetadata
from demo_rl.errors import DemoFileError

LIBVER = ("v108", "v112")
"""HDF5 format bounds: 1.8 allows large (dense) attributes, e.g. a map's JSON; HDF5 1.12 reads the files."""

EPISODE_RE = re.compile(r"episode_(\d+)")
"""Names of episode groups at the root of the file."""

COMPLETE_ATTR = "complete"
"""Episode attribute written last; a group without it is an interrupted write and is ignored."""


def open_h5(path: str | Path, mode: str) -> h5py.File:
    """Open ``path`` with h5py; any failure becomes a one-line :class:`DemoFileError`.

    Args:
        path: the HDF5 file.
        mode: ``"r"``, ``"a"`` (must exist) or ``"w"`` (truncate).

    Raises:
        DemoFileError: if the file is missing, not HDF5, truncated or locked by another process.
    """
    p = Path(path)
    if mode != "w" and not p.exists():
        raise DemoFileError(f"{p}: no such file")
    if p.is_dir():
        raise DemoFileError(f"{p}: is a directory, expected an HDF5 demo file")
    kwargs: dict[str, Any] = {"libver": LIBVER} if mode != "r" else {}
    if mode != "w":
        try:
            with open(p, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
                check_global_heaps(data, str(p))
        except (OSError, ValueError):  # an empty file cannot be mapped; h5py says what is wrong with it
            pass
    try:
        return h5py.File(p, mode, **kwargs)
    except OSError as exc:
        reason = _reason(exc)
        if mode != "w" and not h5py.is_hdf5(p):
            raise DemoFileError(f"{p}: not an HDF5 file ({reason})") from None
        raise DemoFileError(f"{p}: cannot open HDF5 file, it is corrupt or truncated ({reason})") from None


def open_h5_image(image: io.BytesIO, mode: str, where: str) -> h5py.File:
    """Open an in-memory file image (``mode`` ``"a"``: the bytes of a file, ``"w"``: an empty buffer) with h5py;
    a failure becomes a one-line :class:`DemoFileError` naming ``where``, as :func:`open_h5` does."""
    check_global_heaps(image.getvalue(), where)
    try:
        return h5py.File(image, mode, libver=LIBVER)
    except OSError as exc:
        raise DemoFileError(f"{where}: cannot open HDF5 file, it is corrupt or truncated ({_reason(exc)})") from None


GCOL_HEADER = 16
"""Bytes of a global heap collection's header ("GCOL", version 1, 3 reserved, the 8-byte size) and of an object's
header in it (2-byte index, 2-byte reference count, 4 reserved, the 8-byte size)."""


def check_global_heaps(data: Any, where: str) -> None:
    """Refuse a file whose global heap (where HDF5 keeps variable-length strings, e.g. the metadata's JSON) has
    a free-space entry of size 0.

    HDF5 (2.0) walks a collection's objects by their sizes and, on that entry, steps by 0 forever: ``demos
    validate`` hung inside the C library, where no signal reaches it (found by the demo-file fuzzer: 9 zeroed bytes
    of an object header). The global heap has no checksum, unlike the object headers and B-trees of the format
    demo-rl writes, so this walk, the library's own, runs before h5py opens a file. A "GCOL" found by chance in
    other data is skipped unless its header is a collection's (version 1, at least 4 kB, inside the file).

    Raises:
        DemoFileError: naming the damaged collection.
    """
    size = len(data)
    at = data.find(b"GCOL")
    while at != -1:
        end = at + int.from_bytes(data[at + 8 : at + 16], "little")
        if data[at + 4 : at + 8] == b"\x01\x00\x00\x00" and at + 4096 <= end <= size:
            p = at + GCOL_HEADER
            while p + GCOL_HEADER <= end:
                index = int.from_bytes(data[p : p + 2], "little")
                length = int.from_bytes(data[p + 8 : p + 16], "little")
                step = GCOL_HEADER + (length + 7) // 8 * 8 if index else length
                if step == 0:
                    raise DemoFileError(
                        f"{where}: the file is damaged (global heap at byte {at}: an empty free-space entry at "
                        f"byte {p}); it cannot be read"
                    )
                p += step
        at = data.find(b"GCOL", at + 4)


def _reason(exc: BaseException) -> str:
    """Return the informative part of an h5py error, on one line."""
    text = " ".join(str(exc).split())
    m = re.search(r"\(([^()]*)\)\s*$", text)
    return m.group(1) if m else (text or type(exc).__name__)


def episode_ids(f: h5py.File) -> tuple[list[int], list[str]]:
    """Return the sorted ids of the complete episode groups, and the names of incomplete ones."""
    complete, incomplete = [], []
    for name in f:
        m = EPISODE_RE.fullmatch(name)
        if m is None:
            continue
        obj = f.get(name)
        if isinstance(obj, h5py.Group) and bool(obj.attrs.get(COMPLETE_ATTR, False)):
            complete.append(int(m.group(1)))
        else:
            incomplete.append(name)
    return sorted(complete), incomplete


def write_episode(f: h5py.File, index: int, ep: Episode, *, recorded_utc: str) -> None:
    """Write ``ep`` as group ``episode_{index}`` (replacing an interrupted write's leftover), marked complete.

    The caller updates the root counters and closes the file.
    """
    name = f"episode_{index}"
    if name in f:
        del f[name]
    g = f.create_group(name)
    _put(g, "observations", ep.observations)
    _put(g, "actions", ep.actions)
    _put(g, "rewards", np.asarray(ep.rewards, dtype=np.float64))
    _put(g, "terminations", np.asarray(ep.terminations, dtype=bool))
    _put(g, "truncations", np.asarray(ep.truncations, dtype=bool))
    infos = g.create_group("infos")
    for key, arr in ep.infos.items():
        _put(infos, key, np.asarray(arr, dtype=np.float64))
    if ep.key_states is not None:
        _put(g, "key_states", np.asarray(ep.key_states, dtype=np.uint8))
    if ep.interventions is not None and ep.agent_actions is not None:
        _put(g, "interventions", np.asarray(ep.interventions, dtype=np.uint8))
        _put(g, "agent_actions", np.asarray(ep.agent_actions))
    attrs: dict[str, Any] = {
        "id": index,
        "total_steps": ep.num_steps,
        "success": bool(ep.success),
        "time_s": float(ep.time_s),
        "map": ep.map_spec,
        "participant": ep.participant,
        "driver": ep.driver,
        "recorded_utc": recorded_utc,
        "has_key_states": ep.key_states is not None,
    }
    if ep.seed is not None:
        attrs["seed"] = int(ep.seed)
    if ep.difficulty is not None:
        attrs["difficulty"] = float(ep.difficulty)
    g.attrs.update(attrs)
    g.attrs[COMPLETE_ATTR] = True


def _put(g: h5py.Group, name: str, data: np.ndarray) -> None:
    """Write a dataset with a Fletcher-32 checksum, so damaged bytes are detected when it is read."""
    g.create_dataset(name, data=data, fletcher32=True, chunks=data.shape if data.size else None)


def read_metadata(f: h5py.File, where: str) -> DemoMetadata:
    """Read and check the root metadata of an open file.

    Raises:
        DemoFileError: if the metadata is missing, of a newer schema or malformed.
    """
    try:
        attrs = dict(f.attrs)
    except (OSError, RuntimeError, KeyError) as exc:
        raise DemoFileError(f"{where}: cannot read the root attributes ({_reason(exc)})") from None
    meta = DemoMetadata.from_attrs(attrs, where=where)
    for name in ("total_episodes", "total_steps"):
        if name not in attrs:
            raise DemoFileError(f"{where}: missing metadata attribute {name!r}")
    return meta


def iter_episodes(f: h5py.File, meta: DemoMetadata, where: str) -> Iterator[Episode]:
    """Read and check every complete episode of an open file, in id order.

    Raises:
        DemoFileError: naming the episode and the first problem found in it.
    """
    ids, _ = episode_ids(f)
    for i in ids:
        yield read_episode(f[f"episode_{i}"], meta, where=f"{where}: episode_{i}", index=i, source=where)


def read_episode(g: h5py.Group, meta: DemoMetadata, *, where: str, index: int, source: str) -> Episode:
    """Read one episode group and check it against ``meta``.

    Raises:
        DemoFileError: for a missing or unreadable dataset or attribute, or an inconsistent episode.
    """
    try:
        data = {name: _dataset(g, name, where) for name in _DATASETS}
        key_states = _dataset(g, "key_states", where) if "key_states" in g else None
        assist = {n: _dataset(g, n, where) if n in g else None for n in ("interventions", "agent_actions")}
        info_group = g.get("infos")
        infos: dict[str, np.ndarray] = {}
        if isinstance(info_group, h5py.Group):
            infos = {k: np.asarray(_dataset(info_group, k, f"{where}: infos")) for k in info_group}
        attrs = dict(g.attrs)
    except DemoFileError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError) as exc:
        raise DemoFileError(f"{where}: unreadable, the file is corrupt or truncated ({_reason(exc)})") from None
    for name in ("success", "time_s", "map", "driver"):
        if name not in attrs:
            raise DemoFileError(f"{where}: missing attribute {name!r}")
    if key_states is not None and not meta.key_names:
        raise DemoFileError(f"{where}: has key_states but the file declares no key_names")
    seed = attrs.get("seed")
    difficulty = attrs.get("difficulty")
    ep = Episode(
        observations=data["observations"],
        actions=data["actions"],
        rewards=data["rewards"],
        terminations=np.asarray(data["terminations"], dtype=bool),
        truncations=np.asarray(data["truncations"], dtype=bool),
        success=bool(attrs["success"]),
        time_s=float(attrs["time_s"]),
        map_spec=_text(attrs["map"]),
        driver=_text(attrs["driver"]),
        participant=_text(attrs.get("participant", "")),
        seed=None if seed is None else int(seed),
        difficulty=None if difficulty is None else float(difficulty),
        key_states=key_states,
        infos=infos,
        interventions=assist["interventions"],
        agent_actions=assist["agent_actions"],
        recorded_utc=_text(attrs.get("recorded_utc", "")),
        index=index,
        source=source,
    )
    problem = episode_problem(ep, meta)
    if problem is not None:
        raise DemoFileError(f"{where}: {problem}")
    return ep


_DATASETS = ("observations", "actions", "rewards", "terminations", "truncations")


def _dataset(g: h5py.Group, name: str, where: str) -> np.ndarray:
    """Read the whole dataset ``g[name]``; raise :class:`DemoFileError` if it is missing or not a dataset."""
    obj = g.get(name)
    if obj is None:
        raise DemoFileError(f"{where}: missing dataset {name!r}")
    if not isinstance(obj, h5py.Dataset):
        raise DemoFileError(f"{where}: {name!r} is not a dataset")
    return np.asarray(obj[()])


def _text(value: Any) -> str:
    """Decode an HDF5 string attribute to ``str``."""
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


__all__ = [
    "COMPLETE_ATTR",
    "LIBVER",
    "episode_ids",
    "iter_episodes",
    "open_h5",
    "read_episode",
    "read_metadata",
    "write_episode",
]
