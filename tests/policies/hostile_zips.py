"""Hostile model zips of every kind found by issue 34, built from one small valid car model.

Each builder writes one file of at most 20 MB on disk. The inflating ones (a 1 GiB ``card.json`` in a 1 MB zip)
are written with a precomputed deflate block (:class:`_RepeatedDeflate`), so building one costs a CRC pass, not
compressing a gigabyte.
"""

from __future__ import annotations

import io
import json
import pickle
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any


class _Payload:
    """Unpickling this runs ``code``."""

    def __init__(self, code: str) -> None:
        self.code = code

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (exec, (self.code,))


def _entries(src: Path) -> list[tuple[zipfile.ZipInfo, bytes]]:
    with zipfile.ZipFile(src) as zf:
        return [(info, zf.read(info.filename)) for info in zf.infolist()]


def _rewrite(src: Path, out: Path, replace: dict[str, bytes | None], extra: tuple[tuple[str, bytes], ...] = ()) -> Path:
    """``src`` with entries replaced (None: dropped) and ``extra`` entries appended."""
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for info, blob in _entries(src):
            if info.filename in replace:
                new = replace[info.filename]
                if new is not None:
                    zf.writestr(info.filename, new)
            else:
                zf.writestr(info, blob)
        for name, blob in extra:
            zf.writestr(name, blob)
    return out


def _card(src: Path) -> dict[str, Any]:
    with zipfile.ZipFile(src) as zf:
        card: dict[str, Any] = json.loads(zf.read("card.json"))
    return card


def card_edit(edit: Callable[[dict[str, Any]], None]) -> Callable[[Path, Path, Path], Path]:
    """A builder that rewrites the card with ``edit``."""

    def build(src: Path, out: Path, marker: Path) -> Path:
        card = _card(src)
        edit(card)
        return _rewrite(src, out, {"card.json": json.dumps(card).encode()})

    return build


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(card: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = card
        for p in parents:
            node = node[p]
        node[last] = value

    return edit


def _mixture(k: int) -> Callable[[dict[str, Any]], None]:
    def edit(card: dict[str, Any]) -> None:
        card["policy"]["action_head"] = "mixture"
        card["policy"]["mixture_components"] = k

    return edit


def _shape(shape: list[int], n: int) -> Callable[[dict[str, Any]], None]:
    def edit(card: dict[str, Any]) -> None:
        card["observation_space"] = {"shape": shape, "low": [-1.0] * n, "high": [1.0] * n}

    return edit


def deep_card(src: Path, out: Path, marker: Path) -> Path:
    """A card whose recipe is nested 200,000 deep (400 kB of JSON)."""
    text = json.dumps({**_card(src), "recipe": "@"}).replace('"@"', "[" * 200_000 + "]" * 200_000)
    return _rewrite(src, out, {"card.json": text.encode()})


class _RepeatedDeflate:
    """A stand-in for zipfile's compressor: every ``compress`` of the same chunk returns one precomputed
    full-flushed deflate block (valid to repeat: a full flush resets the dictionary)."""

    def __init__(self, chunk: bytes) -> None:
        c = zlib.compressobj(9, zlib.DEFLATED, -15)
        self.block = c.compress(chunk) + c.flush(zlib.Z_FULL_FLUSH)
        self.end = c.flush(zlib.Z_FINISH)

    def compress(self, data: bytes) -> bytes:
        return self.block

    def flush(self) -> bytes:
        return self.end


def inflating(name: str, gib: int) -> Callable[[Path, Path, Path], Path]:
    """A builder whose entry ``name`` inflates to ``gib`` GiB of spaces (the zip is about 1 MB per GiB)."""

    def build(src: Path, out: Path, marker: Path) -> Path:
        chunk = b" " * (1 << 22)
        _rewrite(src, out, {name: None})
        with (
            zipfile.ZipFile(out, "a", compression=zipfile.ZIP_DEFLATED) as zf,
            zf.open(name, "w", force_zip64=True) as fh,
        ):
            fh._compressor = _RepeatedDeflate(chunk)  # type: ignore[attr-defined]
            for _ in range(gib * 256):
                fh.write(chunk)
        return out

    return build


def many_entries(src: Path, out: Path, marker: Path) -> Path:
    """The model plus 20,000 empty entries."""
    _rewrite(src, out, {})
    with zipfile.ZipFile(out, "a", compression=zipfile.ZIP_STORED) as zf:
        for i in range(20_000):
            zf.writestr(f"e{i}", b"")
    return out


def duplicate_card(src: Path, out: Path, marker: Path) -> Path:
    """Two ``card.json`` entries: the first valid, the second claiming another architecture."""
    card = _card(src)
    card["policy"]["net_arch"] = [64, 64]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns of the duplicate name
        return _rewrite(src, out, {}, (("card.json", json.dumps(card).encode()),))


def _patch_card_header(src: Path, out: Path, patch: Callable[[bytearray, int], None]) -> Path:
    """``src`` stored uncompressed, with ``patch(buf, offset)`` applied at the local and central headers of
    ``card.json`` (offset: the header's start)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for info, blob in _entries(src):
            zf.writestr(info.filename, blob)
    data = bytearray(buf.getvalue())
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as zf:
        local = zf.getinfo("card.json").header_offset
    central = data.rfind(b"PK\x01\x02", 0, data.rfind(b"PK\x05\x06"))
    while data[central + 46 : central + 46 + 9] != b"card.json":
        central = data.rfind(b"PK\x01\x02", 0, central)
    patch(data, local + 6)  # the local header's flags field
    patch(data, central + 8)  # the central header's flags field
    out.write_bytes(bytes(data))
    return out


def encrypted_card(src: Path, out: Path, marker: Path) -> Path:
    """``card.json`` flagged as encrypted."""

    def patch(buf: bytearray, at: int) -> None:
        buf[at] |= 0x01

    return _patch_card_header(src, out, patch)


def unknown_method(src: Path, out: Path, marker: Path) -> Path:
    """``card.json`` compressed with an unknown method (99)."""

    def patch(buf: bytearray, at: int) -> None:
        buf[at + 2 : at + 4] = (99).to_bytes(2, "little")

    return _patch_card_header(src, out, patch)


def bad_crc(src: Path, out: Path, marker: Path) -> Path:
    """One byte of the stored ``card.json`` changed (its CRC no longer matches)."""
    _patch_card_header(src, out, lambda buf, at: None)
    data = bytearray(out.read_bytes())
    at = data.find(b'"vehicle"')
    data[at + 1] ^= 0x20
    out.write_bytes(bytes(data))
    return out


def not_a_zip(src: Path, out: Path, marker: Path) -> Path:
    out.write_bytes(b"PK\x03\x04" + bytes(range(256)) * 64)
    return out


def truncated(src: Path, out: Path, marker: Path) -> Path:
    data = src.read_bytes()
    out.write_bytes(data[: len(data) // 2])
    return out


def _torch_blob(obj: Any, legacy: bool = False) -> bytes:
    import torch as th

    buf = io.BytesIO()
    th.save(obj, buf, _use_new_zipfile_serialization=not legacy)
    return buf.getvalue()


def _marker_code(marker: Path) -> str:
    return f"open({str(marker)!r}, 'w').write('ran')"


def reduce_weights(src: Path, out: Path, marker: Path) -> Path:
    """``policy.pth`` holding a ``__reduce__`` pickle that writes ``marker``."""
    return _rewrite(src, out, {"policy.pth": _torch_blob({"w": _Payload(_marker_code(marker))})})


def legacy_evil_weights(src: Path, out: Path, marker: Path) -> Path:
    """``policy.pth`` in torch's legacy (non-zip) format, with a ``__reduce__`` pickle."""
    return _rewrite(src, out, {"policy.pth": _torch_blob({"w": _Payload(_marker_code(marker))}, legacy=True)})


def raw_pickle_weights(src: Path, out: Path, marker: Path) -> Path:
    """``policy.pth`` as a plain pickle that writes ``marker``."""
    return _rewrite(src, out, {"policy.pth": pickle.dumps(_Payload(_marker_code(marker)))})


def _state(src: Path) -> dict[str, Any]:
    import torch as th

    with zipfile.ZipFile(src) as zf:
        state: dict[str, Any] = th.load(io.BytesIO(zf.read("policy.pth")), weights_only=True)
    return state


def nan_weights(src: Path, out: Path, marker: Path) -> Path:
    state = _state(src)
    state["action_net.weight"][0, 0] = float("nan")
    return _rewrite(src, out, {"policy.pth": _torch_blob(state)})


def extra_weights(src: Path, out: Path, marker: Path) -> Path:
    """``policy.pth`` with an extra 4 MB tensor the card does not describe."""
    import torch as th

    state = _state(src)
    state["evil"] = th.zeros(1 << 20)
    return _rewrite(src, out, {"policy.pth": _torch_blob(state)})


def wide_card_small_weights(src: Path, out: Path, marker: Path) -> Path:
    """The issue's 4 MB zip: the card says ``net_arch [16000, 16000]``, the weights are 4 MB of noise."""
    import torch as th

    card = _card(src)
    card["policy"]["net_arch"] = [16000, 16000]
    state = {"mlp_extractor.policy_net.0.weight": th.rand(1 << 20)}
    return _rewrite(src, out, {"card.json": json.dumps(card).encode(), "policy.pth": _torch_blob(state)})


def ensemble_of(names: list[str], members: dict[str, bool]) -> Callable[[Path, Path, Path], Path]:
    """An ensemble zip whose manifest lists ``names``; ``members`` says which names are stored (True: the model)."""

    def build(src: Path, out: Path, marker: Path) -> Path:
        manifest = {"format": "demo-rl-ensemble", "version": 1, "rule": "vote", "members": names}
        with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as zf:
            zf.writestr("ensemble.json", json.dumps(manifest))
            for name, real in members.items():
                zf.writestr(name, src.read_bytes() if real else b"not a zip")
        return out

    return build


KINDS: dict[str, Callable[[Path, Path, Path], Path]] = {
    "net_arch_negative": card_edit(_set("policy.net_arch", [-5, 512])),
    "net_arch_zero": card_edit(_set("policy.net_arch", [0])),
    "net_arch_1e9": card_edit(_set("policy.net_arch", [10**9])),
    "net_arch_1e400": card_edit(_set("policy.net_arch", [10**400])),
    "net_arch_float": card_edit(_set("policy.net_arch", [8.5])),
    "net_arch_text": card_edit(_set("policy.net_arch", "512")),
    "wide_card_4mb": wide_card_small_weights,
    "over_budget": card_edit(_set("policy.net_arch", [4096] * 8)),
    "mixture_1e8": card_edit(_mixture(10**8)),
    "log_std_1e308": card_edit(_set("policy.log_std_init", 1e308)),
    "log_std_nan": card_edit(_set("policy.log_std_init", float("nan"))),
    "unknown_policy_field": card_edit(_set("policy.n_envs", 10**9)),
    "obs_shape_1e12": card_edit(_shape([10**12], 22)),
    "obs_shape_2d": card_edit(_shape([22, 1], 22)),
    "obs_shape_negative": card_edit(_shape([-1], 0)),
    "obs_shape_other_env": card_edit(_shape([30], 30)),
    "action_shape_wrong": card_edit(_set("action_space", {"shape": [3], "low": [-1] * 3, "high": [1] * 3})),
    "vehicle_unknown": card_edit(_set("vehicle", "tank")),
    "card_deep_200k": deep_card,
    "card_1gib": inflating("card.json", 1),
    "card_8gib": inflating("card.json", 8),
    "weights_1gib": inflating("policy.pth", 1),
    "entries_20k": many_entries,
    "duplicate_card": duplicate_card,
    "encrypted_entry": encrypted_card,
    "unknown_compression": unknown_method,
    "bad_crc": bad_crc,
    "not_a_zip": not_a_zip,
    "truncated": truncated,
    "weights_reduce_pickle": reduce_weights,
    "weights_legacy_pickle": legacy_evil_weights,
    "weights_raw_pickle": raw_pickle_weights,
    "weights_nan": nan_weights,
    "weights_extra_tensor": extra_weights,
    "ensemble_5000_same": ensemble_of(["m.zip"] * 5000, {"m.zip": True}),
    "ensemble_duplicates": ensemble_of(["m.zip", "m.zip"], {"m.zip": True}),
    "ensemble_missing_member": ensemble_of(["m.zip", "gone.zip"], {"m.zip": True}),
    "ensemble_bad_member": ensemble_of(["m.zip", "x.zip"], {"m.zip": True, "x.zip": False}),
}
"""Every hostile zip kind: name → builder(valid model zip, out path, marker path)."""


def build(kind: str, src: Path, out: Path, marker: Path) -> Path:
    """Write the hostile zip ``kind`` at ``out`` from the valid model ``src``."""
    return KINDS[kind](src, out, marker)


__all__ = ["KINDS", "build"]
