"""Low-level HDF5 I/O of demo files: opening with one-line errors, writing and reading episode groups.

The on-disk layout (Minari's, plus demo-rl's metadata) is described in :mod:`demo_rl.data`. An episode group
is written completely, then marked with the attribute ``complete = True`` and counted in the root counters, in
one commit. Readers skip an unmarked group after the counted ones (an interrupted write never shows up as a half
episode), and call a counted group that is unmarked, unreadable or missing damaged (:func:`scan_episodes`).
"""

from __future__ import annotations

import io
import mmap
import re
from collections.abc import Iterator
from dataclasses import dataclass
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


def root_counts(f: h5py.File, where: str) -> tuple[int, int]:
    """The file's own counters ``(total_episodes, total_steps)``: the finished episodes and their steps.

    Raises:
        DemoFileError: counters that are missing or not whole numbers ≥ 0.
    """
    out = []
    for name in ("total_episodes", "total_steps"):
        try:
            value = f.attrs[name]
        except (KeyError, OSError, RuntimeError):
            raise DemoFileError(f"{where}: missing metadata attribute {name!r}") from None
        if not isinstance(value, int | np.integer) or isinstance(value, bool | np.bool_) or int(value) < 0:
            raise DemoFileError(f"{where}: metadata attribute {name!r} is not a count ({str(value)[:40]})")
        out.append(int(value))
    return out[0], out[1]


ABSENT = "is missing (the file counts it as finished)"
"""Why :func:`scan_episodes` calls a group damaged that is not there at all."""


@dataclass(frozen=True)
class EpisodeScan:
    """The episode groups of a file, sorted by what the file says of them (:func:`scan_episodes`)."""

    complete: list[int]
    """Ids of the groups marked ``complete``, sorted."""
    unfinished: list[str]
    """Groups of an interrupted write: not marked complete and not counted by the root counter."""
    damaged: dict[str, str]
    """Groups the root counter counts as finished that are unmarked, unreadable or missing: name → why."""


def scan_episodes(f: h5py.File, counted: int | None = None) -> EpisodeScan:
    """Sort the episode groups of ``f``: complete, unfinished (an interrupted write) or damaged.

    ``counted`` is the root counter ``total_episodes`` (None: unknown, every unmarked group is unfinished). The
    writer marks a group complete and then counts it in one commit, so a group with an id below the counter
    that is not marked, or whose attributes cannot be read (a checksum failure), is damage, never an
    interrupted write; so is a missing group below the counter.
    """
    complete: list[int] = []
    unfinished: list[str] = []
    damaged: dict[str, str] = {}
    seen: set[int] = set()
    for name in f:
        m = EPISODE_RE.fullmatch(name)
        if m is None:
            continue
        i = int(m.group(1))
        seen.add(i)
        counted_here = counted is not None and i < counted
        try:
            obj = f.get(name)
            marked = isinstance(obj, h5py.Group) and COMPLETE_ATTR in obj.attrs and bool(obj.attrs[COMPLETE_ATTR])
        except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
            if counted_here:
                damaged[name] = f"its attributes cannot be read ({_reason(exc)})"
            else:
                unfinished.append(name)
            continue
        if marked:
            complete.append(i)
        elif counted_here:
            damaged[name] = "the file counts it as finished but it is not marked complete"
        else:
            unfinished.append(name)
    for i in range(counted or 0):
        if i not in seen:
            damaged[f"episode_{i}"] = ABSENT
    return EpisodeScan(sorted(complete), unfinished, damaged)


def episode_ids(f: h5py.File) -> tuple[list[int], list[str]]:
    """Return the sorted ids of the complete episode groups, and the names of incomplete ones.

    Raises:
        DemoFileError: a group the root counter counts as finished is damaged (:func:`scan_episodes`): the
            writer must not remove it as an interrupted write.
    """
    try:
        counted: int | None = int(f.attrs["total_episodes"])
    except (KeyError, OSError, RuntimeError, TypeError, ValueError):
        counted = None
    scan = scan_episodes(f, counted)
    if scan.damaged:
        name, why = next(iter(scan.damaged.items()))
        raise DemoFileError(f"{f.filename}: {name} is damaged: {why}")
    return scan.complete, scan.unfinished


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
    if ep.applied_actions is not None and ep.perturbed is not None:
        _put(g, "applied_actions", np.asarray(ep.applied_actions))
        _put(g, "perturbed", np.asarray(ep.perturbed, dtype=np.uint8))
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
        assist = {n: _dataset(g, n, where) if n in g else None for n in _OPTIONAL_DATASETS}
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
        applied_actions=assist["applied_actions"],
        perturbed=assist["perturbed"],
        recorded_utc=_text(attrs.get("recorded_utc", "")),
        index=index,
        source=source,
    )
    problem = episode_problem(ep, meta) or _count_problem(attrs, ep) or map_problem(ep.map_spec)
    if problem is not None:
        raise DemoFileError(f"{where}: {problem}")
    return ep


MAX_MAP_DEPTH = 16
"""Deepest nesting of a stored map's JSON (a map nests 4 deep: obstacles, polygons, points)."""


def map_problem(map_spec: str) -> str | None:
    """What is wrong with an episode's stored map (None: nothing): map JSON must parse (the global heap that
    holds it has no checksum, so a flipped byte there shows only here) and, for a full map, be a valid map."""
    text = map_spec.strip()
    if not text:
        return "its stored map is empty"
    if not text.startswith("{"):  # a map's name or file; JSON that lost its first brace is neither
        looks_like_json = any(c in text for c in '{}[]"\n')
        return "its stored map is neither a map's name nor map JSON" if looks_like_json else None
    from demo_rl.jsonsafe import loads_bounded

    try:
        data = loads_bounded(text, max_depth=MAX_MAP_DEPTH, max_bytes=len(text.encode("utf-8", "replace")))
    except ValueError as exc:
        return f"its stored map is not valid JSON ({str(exc)[:120]})"
    if not isinstance(data, dict):
        return "its stored map is not a JSON object"
    if "size" in data:  # a full map (a test's stub map, e.g. {"name": ..., "obstacles": []}, only parses)
        from demo_rl.errors import MapError
        from demo_rl.maps.io import map_from_dict

        try:
            map_from_dict(data, source="stored map")
        except MapError as exc:
            return f"its stored map is not a valid map ({str(exc)[:160]})"
    return None


def _count_problem(attrs: dict[str, Any], ep: Episode) -> str | None:
    """A stored ``total_steps`` attribute that disagrees with the episode's actions."""
    stored = attrs.get("total_steps")
    if stored is None:
        return None
    try:
        n = int(stored)
    except (TypeError, ValueError):
        return f"attribute total_steps is not a count ({str(stored)[:40]})"
    return None if n == ep.num_steps else f"attribute total_steps says {n} steps, the episode holds {ep.num_steps}"


_DATASETS = ("observations", "actions", "rewards", "terminations", "truncations")
_OPTIONAL_DATASETS = ("interventions", "agent_actions", "applied_actions", "perturbed")
"""Datasets of assisted (schema 2) and perturbed (schema 3) episodes; an older file has none of them."""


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
