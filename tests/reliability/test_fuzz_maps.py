"""Fuzzing map JSON through ``demo-rl maps check`` and ``gym.make(..., map=FILE)``.

Cases start from a valid map and mutate it: keys removed or unknown, values of the wrong type, NaN, ±inf,
±1e308 and subnormal numbers, huge and tiny arenas, huge coordinates, polygons that are degenerate (one point,
collinear, zero area), self-intersecting, of 10,000 vertices, outside the arena or over the start; and
non-maps: other JSON values, cut-off text, deeply nested arrays. Every case must end with a result or one clean
error (``error: ...`` and exit 1 from the CLI, a ``DemoRLError`` from ``gym.make``), never a traceback, a hang
(the worker's timeout) or a crash: the cases run in a separate worker process (:mod:`fuzz_worker`).
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.reliability.fuzz_worker import Worker
from tests.reliability.fuzzing import check_clean, fuzz_settings
from tests.reliability.helpers import record_figures

BASE: dict[str, Any] = {
    "name": "tiny",
    "size": [40, 30],
    "start": {"x": 4, "y": 15, "heading": 0},
    "goal": {"x": 36, "y": 15},
    "obstacles": [[[18, 0], [22, 0], [22, 20], [18, 20]]],
}

SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 0, 1e-9, 1e9, 2**63, -(2**63), 10**400]
numbers = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.floats(min_value=-5, max_value=60),
)
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=4),
    numbers,
    st.lists(numbers, max_size=3),
    st.dictionaries(st.text(max_size=3), numbers, max_size=2),
)
coordinate = st.one_of(st.floats(min_value=-5, max_value=60), numbers)


@st.composite
def polygons(draw: st.DrawFn) -> Any:
    """A polygon, valid or not: random, degenerate, self-intersecting, huge, off the arena, over the start."""
    kind = draw(st.sampled_from(["random", "point", "collinear", "bowtie", "ngon", "scaled", "over_start", "junk"]))
    if kind == "random":
        return draw(st.lists(st.lists(coordinate, min_size=2, max_size=2), min_size=0, max_size=8))
    if kind == "point":
        x = draw(coordinate)
        return [[x, x]] * draw(st.integers(1, 5))
    if kind == "collinear":
        return [[i, 2 * i] for i in range(draw(st.integers(3, 6)))]
    if kind == "bowtie":
        return [[10, 10], [14, 14], [14, 10], [10, 14]]
    if kind == "ngon":
        n = draw(st.sampled_from([3, 50, 1000, 10_000]))
        cx, cy, r = draw(st.floats(5, 35)), draw(st.floats(5, 25)), draw(st.sampled_from([0.5, 3.0, 1e-7, 1e6]))
        star = draw(st.booleans())  # alternate radii: still simple; a spiral of two turns is not
        turns = draw(st.sampled_from([1, 2]))
        return [
            [
                cx + r * (0.5 if star and i % 2 else 1) * math.cos(2 * math.pi * turns * i / n),
                cy + r * math.sin(2 * math.pi * turns * i / n),
            ]
            for i in range(n)
        ]
    if kind == "scaled":
        s = draw(st.sampled_from([1e-300, 1e-12, 1e6, 1e150, 1e300]))
        return [[x * s, y * s] for x, y in ([0, 0], [4, 0], [4, 3], [0, 3])]
    if kind == "over_start":
        return [[2, 13], [6, 13], [6, 17], [2, 17]]
    return draw(junk)


MUTATIONS = ["drop_key", "unknown_key", "junk_value", "size", "start", "goal", "goal_radius", "obstacles", "name"]


@st.composite
def map_documents(draw: st.DrawFn) -> str:
    """The text of a (usually broken) map file."""
    form = draw(st.sampled_from(["mutated"] * 5 + ["valid"] * 2 + ["other_json", "cut_text", "nested"]))
    if form == "valid":  # boxes between start and goal, maybe blocking the way: a map or "no path"
        boxes = []
        for _ in range(draw(st.integers(0, 4))):
            x, y = draw(st.floats(8, 30)), draw(st.floats(0, 28))
            w, h = draw(st.floats(0.2, 6)), draw(st.floats(0.2, 12))
            boxes.append([[x, y], [x + w, y], [x + w, y + h], [x, y + h]])
        heading = draw(st.floats(-10, 10))
        return json.dumps({**BASE, "obstacles": boxes, "start": {"x": 4, "y": 15, "heading": heading}})
    if form == "other_json":
        return json.dumps(draw(junk))
    if form == "nested":
        depth = draw(st.sampled_from([10, 1000, 100_000]))
        return '{"name": "n", "size": ' + "[" * depth + "]" * depth + "}"
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(MUTATIONS))
        if op == "drop_key" and doc:
            doc.pop(draw(st.sampled_from(sorted(doc))))
        elif op == "unknown_key":
            doc[draw(st.text(min_size=1, max_size=6))] = draw(junk)
        elif op == "junk_value":
            doc[draw(st.sampled_from(sorted(BASE)))] = draw(junk)
        elif op == "size":
            doc["size"] = draw(st.one_of(st.lists(numbers, min_size=2, max_size=2), junk))
        elif op in ("start", "goal"):
            keys = ("x", "y", "heading") if op == "start" else ("x", "y")
            doc[op] = {k: draw(st.one_of(coordinate, junk)) for k in keys if draw(st.integers(0, 9))}
        elif op == "goal_radius":
            doc["goal_radius"] = draw(st.one_of(numbers, junk))
        elif op == "obstacles":
            doc["obstacles"] = draw(st.lists(polygons(), max_size=3))
        elif op == "name":
            doc["name"] = draw(junk)
    text = json.dumps(doc)  # NaN and Infinity become the tokens Python's json reads back
    if form == "cut_text":
        text = text[: draw(st.integers(0, len(text)))]
    return text


def _fuzz(worker: Worker, tmp_path: Path, text: str, outcomes: dict[str, int], vehicle: str) -> None:
    path = tmp_path / "fuzz.json"
    path.write_text(text, encoding="utf-8")
    for case in (
        {"kind": "maps_check", "path": str(path)},
        {"kind": "gym_make", "path": str(path), "vehicle": vehicle},
    ):
        check_clean(worker.run(case), {**case, "text": text[:500]}, outcomes)


def _with(**changes: Any) -> str:
    return json.dumps({**BASE, **changes})


def _ngon(n: int, cx: float = 30.0, cy: float = 8.0, r: float = 3.0, turns: int = 1) -> list[list[float]]:
    return [
        [cx + r * math.cos(2 * math.pi * turns * i / n), cy + r * math.sin(2 * math.pi * turns * i / n)]
        for i in range(n)
    ]


# Inputs that found bugs (and the named cases): always tried, before the generated ones.
REGRESSIONS = [
    '{"name": "n", "size": ' + "[" * 100_000 + "]" * 100_000 + "}",  # RecursionError in json
    _with(obstacles=[_ngon(10_000)]),  # a 10,000-vertex polygon
    _with(obstacles=[_ngon(10_000, turns=2)]),  # ... self-intersecting
    _with(size=[1e308, 1e308], goal={"x": 9e307, "y": 15}),  # a huge arena
    _with(size=[1e-300, 1e-300]),  # a tiny one
    _with(obstacles=[[[2, 13], [6, 13], [6, 17], [2, 17]]]),  # start inside an obstacle
    _with(obstacles=[[[0, 0], [1, 1], [2, 2]]]),  # zero area
    _with(start={"x": math.nan, "y": 15, "heading": math.inf}),
]


def _run(worker: Worker, tmp_path: Path, examples: int, slow: bool) -> dict[str, int]:
    outcomes: dict[str, int] = {}
    tried = [0]

    @fuzz_settings(examples, slow=slow)
    @given(text=map_documents(), vehicle=st.sampled_from(["car", "drone"]))
    def fuzz(text: str, vehicle: str) -> None:
        tried[0] += 1
        _fuzz(worker, tmp_path, text, outcomes, vehicle)

    for i, text in enumerate(REGRESSIONS):
        tried[0] += 1
        _fuzz(worker, tmp_path, text, outcomes, ("car", "drone")[i % 2])
    fuzz()
    record_figures(f"fuzz_maps[{'slow' if slow else 'default'}]", map_documents=tried[0], outcomes=outcomes)
    return outcomes


def test_fuzz_map_files(worker: Worker, tmp_path: Path) -> None:
    outcomes = _run(worker, tmp_path, 60, slow=False)
    assert outcomes.get("error", 0) > 0


@pytest.mark.slow
def test_fuzz_map_files_long(worker: Worker, tmp_path: Path) -> None:
    _run(worker, tmp_path, 600, slow=True)
