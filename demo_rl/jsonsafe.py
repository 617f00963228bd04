"""JSON from files and sockets a user does not control: nesting and size are bounded before parsing.

Python's ``json`` parser recurses once per nesting level, so a 2,000-byte frame of ``[[[[...`` raises
``RecursionError`` and a card nested 200,000 deep blows the stack. :func:`loads_bounded` measures the nesting
of the text first, in one linear pass that does not recurse, and parses only text within the bound
(a leaf module: the model cards, the ensemble manifest and the key bridge all use it).
"""

from __future__ import annotations

import json
import re
from typing import Any

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')
"""A JSON string literal (brackets inside strings do not nest)."""
_BRACKETS = re.compile(rb"[\[\]{}]")


class JSONLimitError(ValueError):
    """Text that is too large or too deeply nested to be parsed (the message says which, on one line)."""


def nesting_depth(blob: bytes) -> int:
    """The deepest bracket nesting of JSON text ``blob`` (brackets inside strings are ignored; unbalanced text
    gets the depth it reaches)."""
    depth = deepest = 0
    for m in _BRACKETS.finditer(_STRING.sub(b'""', blob)):
        if m.group() in (b"[", b"{"):
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


def loads_bounded(blob: bytes | str, *, max_depth: int, max_bytes: int) -> Any:
    """Parse JSON text of at most ``max_bytes`` bytes nested at most ``max_depth`` deep.

    Raises:
        JSONLimitError: text over either bound (nothing is parsed).
        ValueError: text that is not JSON (``json.JSONDecodeError``, or a number over Python's digit limit).
    """
    data = blob.encode("utf-8", "surrogatepass") if isinstance(blob, str) else bytes(blob)
    if len(data) > max_bytes:
        raise JSONLimitError(f"{len(data):,} bytes of JSON, over the limit of {max_bytes:,}")
    depth = nesting_depth(data)
    if depth > max_depth:
        raise JSONLimitError(f"JSON nested {depth} deep, over the limit of {max_depth}")
    try:
        return json.loads(data)
    except RecursionError:  # unreachable within max_depth; kept so that no caller ever sees one
        raise JSONLimitError(f"JSON nested too deep to parse (limit {max_depth})") from None


__all__ = ["JSONLimitError", "loads_bounded", "nesting_depth"]
