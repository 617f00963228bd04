"""Frozen dataclass configs loaded from plain dicts or YAML, with unknown keys rejected.

Configs are frozen dataclasses whose fields are documented where they are declared. YAML only appears at the
edges (:func:`load_yaml`); everything inside the library passes dataclass instances around. Misspelled keys are
the classic source of silently ignored settings (HighwayEnv's lesson), so :func:`from_dict` raises a
:class:`~demo_rl.errors.ConfigError` that names the unknown key and the allowed ones.
"""

from __future__ import annotations

import dataclasses
import math
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

import yaml

from demo_rl.errors import ConfigError

T = TypeVar("T")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; raise :class:`ConfigError` for a missing or malformed file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read config file ({exc.strerror or exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}: invalid YAML{where}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def _convert(value: Any, tp: Any, where: str) -> Any:
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: invalid value {value!r}")
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise ConfigError(f"{where}: {value!r} is not one of {', '.join(map(repr, allowed))}")
        return value
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return from_dict(tp, value, where=where)
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__}")
        args = get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
            items = [_convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))]
        else:
            item_tp = args[0] if args else Any
            items = [_convert(v, item_tp, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        kt, vt = get_args(tp) or (Any, Any)
        return {_convert(k, kt, where): _convert(v, vt, f"{where}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if tp is Path:
        if not isinstance(value, (str, Path)):
            raise ConfigError(f"{where}: expected a path, got {value!r}")
        return Path(value)
    return value


def _is_old_default(value: Any, default: Any) -> bool:
    """Whether ``value`` says no more than ``default`` (a mapping: each of its keys with the default's value)."""
    if isinstance(value, Mapping) and isinstance(default, Mapping):
        return all(k in default and _is_old_default(v, default[k]) for k, v in value.items())
    return bool(value == default)


def _without_removed(cls: type, data: Mapping[str, Any], where: str) -> Mapping[str, Any]:
    """``data`` less the keys ``cls.REMOVED_KEYS`` lists (``{key: (old default, message)}``) that hold their old
    default (a stored config from before the removal loads as it ran); a removed key set to anything else is a
    :class:`ConfigError` with the message. The old default may be a predicate instead: whether a value has no
    effect (e.g. a block that is switched off)."""
    removed: dict[str, tuple[Any, str]] = getattr(cls, "REMOVED_KEYS", {})
    if not removed or not any(k in removed for k in data):
        return data
    for k, v in data.items():
        if k not in removed:
            continue
        old = removed[k][0]
        if not (old(v) if callable(old) else _is_old_default(v, old)):
            raise ConfigError(f"{where}.{k}: {removed[k][1]}")
    return {k: v for k, v in data.items() if k not in removed}


def _with_moved(cls: type, data: Mapping[str, Any], where: str) -> Mapping[str, Any]:
    """``data`` with the keys ``cls.MOVED_KEYS`` lists (``{old key: block}``) moved into their block, so that a
    file from before the move loads with the same meaning; a key given in both places with two values is a
    :class:`ConfigError`."""
    moved: dict[str, str] = getattr(cls, "MOVED_KEYS", {})
    if not any(k in moved for k in data):
        return data
    out = {k: v for k, v in data.items() if k not in moved}
    for key, block in moved.items():
        if key not in data:
            continue
        inner = out.get(block) or {}
        if not isinstance(inner, Mapping):
            raise ConfigError(f"{where}.{block}: expected a mapping, got {type(inner).__name__}")
        if key in inner and inner[key] != data[key]:
            raise ConfigError(f"{where}.{key}: also given as {block}.{key} with another value; keep {block}.{key}")
        out[block] = {**inner, key: data[key]}
    return out


def _merged(f: dataclasses.Field[Any], value: Any) -> Any:
    """A block of ``MERGED_BLOCKS``: the mapping laid over the field's default (the keys it leaves out keep the
    default's values, not the block type's own defaults)."""
    if not isinstance(value, Mapping) or f.default_factory is dataclasses.MISSING:
        return value
    return {**to_dict(f.default_factory()), **value}


def from_dict(cls: type[T], data: Mapping[str, Any], *, where: str = "config") -> T:
    """Build the dataclass ``cls`` from ``data``, converting nested dataclasses and rejecting unknown keys.

    Args:
        cls: a dataclass type.
        data: the raw mapping (e.g. parsed YAML).
        where: a prefix naming the source in error messages (a file name or a dotted key path).

    Raises:
        ConfigError: for an unknown key, a missing required key or a value of the wrong type.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    data = _with_moved(cls, _without_removed(cls, data, where), where)
    merged: tuple[str, ...] = getattr(cls, "MERGED_BLOCKS", ())
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(fields))})")
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name in data:
            value = _merged(f, data[name]) if name in merged else data[name]
            kwargs[name] = _convert(value, hints[name], f"{where}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{where}: missing required key {name!r}")
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def to_dict(obj: Any) -> Any:
    """Turn a (nested) dataclass into plain YAML/JSON-friendly Python values."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): to_dict(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def replace_from_dict(obj: T, overrides: Mapping[str, Any], *, where: str = "config") -> T:
    """Return a copy of the dataclass ``obj`` with ``overrides`` applied (nested mappings merge)."""
    base = to_dict(obj)

    def merge(a: dict[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
        out = dict(a)
        for k, v in b.items():
            if isinstance(v, Mapping) and isinstance(out.get(k), dict):
                out[k] = merge(out[k], v)
            else:
                out[k] = v
        return out

    return from_dict(type(obj), merge(base, overrides), where=where)


__all__ = ["from_dict", "load_yaml", "replace_from_dict", "to_dict"]


def project_file(relative: str | Path) -> Path:
    """A file shipped at the top of the demo-rl repository (``pipelines/…``, ``demos/…``, ``models/…``).

    Looked up relative to the working directory first, then next to the ``demo_rl`` package (a source checkout).
    """
    p = Path(relative)
    if p.is_absolute() or p.exists():
        return p
    repo = Path(__file__).resolve().parent.parent / p
    if repo.exists():
        return repo
    raise ConfigError(f"{p}: not found (looked in the working directory and in the demo-rl checkout)")
