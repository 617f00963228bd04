"""The five built-in evaluation maps A–E (JSON files shipped with the package).

A–C are validation maps; D and E are test maps that training must never use (the curriculum and the random
generator never load them, and :func:`training_maps` excludes them).
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

from demo_rl.errors import MapError
from demo_rl.maps.io import load_map, map_from_json
from demo_rl.maps.model import MazeMap

BUILTIN_NAMES = ("A", "B", "C", "D", "E")
VALIDATION_MAPS = ("A", "B", "C")
TEST_MAPS = ("D", "E")


def builtin_map(name: str) -> MazeMap:
    """Load built-in map ``name`` (one of A–E, case-insensitive)."""
    key = name.upper()
    if key not in BUILTIN_NAMES:
        raise MapError(f"unknown built-in map {name!r} (built-in: {', '.join(BUILTIN_NAMES)})")
    return _load_builtin(key)


@functools.cache
def _load_builtin(key: str) -> MazeMap:
    text = resources.files("demo_rl.maps").joinpath("builtin", f"{key}.json").read_text(encoding="utf-8")
    return map_from_json(text, source=f"built-in map {key}")


def resolve_map(spec: str | Path | MazeMap) -> MazeMap:
    """A map from a built-in name, a JSON file path or a :class:`MazeMap`."""
    if isinstance(spec, MazeMap):
        return spec
    s = str(spec)
    if s.upper() in BUILTIN_NAMES:
        return builtin_map(s)
    if s.lstrip().startswith("{"):
        return map_from_json(s, source="inline map")
    p = Path(s)
    if p.suffix.lower() == ".json" or p.exists():
        return load_map(p)
    raise MapError(f"unknown map {s!r}: not a built-in name ({', '.join(BUILTIN_NAMES)}) nor a map file")


def training_maps() -> tuple[str, ...]:
    """Built-in maps that training may look at (never the test maps D and E)."""
    return VALIDATION_MAPS
