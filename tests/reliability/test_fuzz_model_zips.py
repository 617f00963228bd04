"""Fuzzing model zips through the agent loader (what ``evaluate``, ``watch``, ``record --assist``, ``finetune
--init``, ``pretrain --init/--expert`` and ``ensemble`` call): the card's fields, the zip's entries (names and
sizes) and its bytes (issue 34's classes: hostile card fields, inflating or repeated entries, broken structure).

Every case must load or end in one clean error, within the worker's timeout, with the worker's memory bounded
(:data:`PEAK_MB`); a card that loads must describe what the vehicle's env gives. The cases run in a worker
process (:mod:`fuzz_worker`), so a crash inside torch's or zipfile's C code fails the case, not pytest.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from demo_rl.policies.testing import tiny_model
from tests.reliability.fuzz_worker import Worker
from tests.reliability.fuzzing import check_clean, fuzz_settings
from tests.reliability.helpers import record_figures
from tests.reliability.test_fuzz_demo_files import mutate, mutations

PEAK_MB = 1024
"""The most memory the worker may have used by the end of any case (issue 34's bound)."""

CARD_PATHS = (
    "vehicle",
    "format",
    "version",
    "observation",
    "observation.lidar",
    "observation.standstill_time",
    "observation.standstill_hold",
    "policy",
    "policy.net_arch",
    "policy.net_arch.0",
    "policy.activation",
    "policy.action_head",
    "policy.mixture_components",
    "policy.log_std_init",
    "residual",
    "observation_space",
    "observation_space.shape",
    "observation_space.shape.0",
    "observation_space.low",
    "observation_space.high.3",
    "action_space.shape",
    "action_space.low",
    "recipe",
)
"""Where in the card a value is replaced."""

VALUES = st.one_of(
    st.integers(-(10**12), 10**12),
    st.sampled_from([0, 1, 2, 3, 22, 23, 4096, 4097, 10**9, 10**400, -1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["car", "drone", "mixture", "gaussian", "relu", "tanh", "heuristic"]),
    st.booleans(),
    st.none(),
    st.lists(st.integers(-5, 5000), max_size=6),
    st.lists(st.floats(allow_nan=True), max_size=4),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=3),
    st.integers(1, 300).map(lambda n: json.loads("[" * n + "]" * n)),
)
"""Hostile JSON values: wrong types, signs, magnitudes, non-finite numbers, nesting."""


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tiny_model(tmp_path_factory.mktemp("model") / "good.zip", "car")


def _entries(path: Path) -> list[tuple[str, bytes]]:
    with zipfile.ZipFile(path) as zf:
        return [(i.filename, zf.read(i.filename)) for i in zf.infolist()]


def _zip(entries: list[tuple[str, bytes]]) -> bytes:
    buf = io.BytesIO()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # duplicate names
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name, blob in entries:
                zf.writestr(name, blob)
    return buf.getvalue()


def _put(card: dict[str, Any], path: str, value: Any) -> None:
    """Set ``card``'s value at dotted ``path`` (a number indexes a list), if the path still leads somewhere."""
    node: Any = card
    *parents, last = path.split(".")
    for p in parents:
        if isinstance(node, list) and p.isdigit() and node:
            node = node[int(p) % len(node)]
        elif isinstance(node, dict):
            node = node.get(p)
        else:
            return
    if isinstance(node, list) and last.isdigit() and node:
        node[int(last) % len(node)] = value
    elif isinstance(node, dict):
        node[last] = value


def _check(worker: Worker, path: Path, case: dict[str, Any], outcomes: dict[str, int]) -> dict[str, Any]:
    answer = worker.run({"kind": "model_load", "path": str(path)}, timeout=30.0)
    check_clean(answer, case, outcomes)
    assert answer["peak_mb"] <= PEAK_MB, (case, answer)
    return answer


def _record(name: str, tried: int, outcomes: dict[str, int]) -> None:
    record_figures(name, zips=tried, outcomes=outcomes)


def test_fuzz_card_fields(worker: Worker, tmp_path: Path, model: Path) -> None:
    entries = _entries(model)
    card = json.loads(dict(entries)["card.json"])
    outcomes: dict[str, int] = {}
    path = tmp_path / "card.zip"
    assert _check(worker, model, {"kind": "the valid model"}, outcomes)["outcome"] == "ok"
    tried = [0]

    @fuzz_settings(40)
    @given(edits=st.lists(st.tuples(st.sampled_from(CARD_PATHS), VALUES), min_size=1, max_size=3))
    def fuzz(edits: list[tuple[str, Any]]) -> None:
        tried[0] += 1
        edited = json.loads(json.dumps(card))
        for where, value in edits:
            _put(edited, where, value)
        text = json.dumps(edited).encode()
        path.write_bytes(_zip([(n, text if n == "card.json" else b) for n, b in entries]))
        answer = _check(worker, path, {"kind": "card", "edits": repr(edits)[:300]}, outcomes)
        if answer["outcome"] == "ok":  # a card that loads describes the car env's sizes
            assert edited["observation_space"]["shape"] == [22] and edited["action_space"]["shape"] == [2]

    fuzz()
    _record("fuzz_model_zips[card]", tried[0], outcomes)
    assert outcomes.get("error", 0) > 0


OVER_INIT_PATHS = (
    "residual",
    "residual.base",
    "residual.scale",
    "base_policy",
    "base_policy.net_arch",
    "base_policy.net_arch.0",
    "base_policy.activation",
    "base_policy.action_head",
    "base_policy.mixture_components",
    "base_policy.log_std_init",
    "policy.action_head",
    "policy.net_arch.0",
)
"""Where in the card of a residual over its frozen start policy a value is replaced (its own fields)."""


@pytest.fixture(scope="module")
def over_init(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from demo_rl.policies.ppo import PPOConfig
    from demo_rl.policies.testing import tiny_residual_model

    tmp = tmp_path_factory.mktemp("over_init")
    ppo = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(8,), action_head="mixture")
    return tiny_residual_model(tmp / "over.zip", tiny_model(tmp / "clone.zip", "car", ppo=ppo), correction_std=0.1)


def test_fuzz_residual_over_init_card_fields(worker: Worker, tmp_path: Path, over_init: Path) -> None:
    """The card fields of a residual over its frozen start policy (``residual.base: init``, ``base_policy``):
    each hostile value loads (and then describes the car env) or ends in one clean error."""
    entries = _entries(over_init)
    card = json.loads(dict(entries)["card.json"])
    outcomes: dict[str, int] = {}
    path = tmp_path / "card.zip"
    assert _check(worker, over_init, {"kind": "the valid residual model"}, outcomes)["outcome"] == "ok"
    tried = [0]
    values = st.one_of(VALUES, st.sampled_from(["init", "none", 0.3, [8], [8, 8], {"net_arch": [4096] * 8}]))

    @fuzz_settings(40)
    @given(edits=st.lists(st.tuples(st.sampled_from(OVER_INIT_PATHS), values), min_size=1, max_size=3))
    def fuzz(edits: list[tuple[str, Any]]) -> None:
        tried[0] += 1
        edited = json.loads(json.dumps(card))
        for where, value in edits:
            _put(edited, where, value)
        text = json.dumps(edited).encode()
        path.write_bytes(_zip([(n, text if n == "card.json" else b) for n, b in entries]))
        answer = _check(worker, path, {"kind": "residual card", "edits": repr(edits)[:300]}, outcomes)
        if answer["outcome"] == "ok":
            assert edited["observation_space"]["shape"] == [22] and edited["action_space"]["shape"] == [2]

    fuzz()
    _record("fuzz_model_zips[residual-over-init card]", tried[0], outcomes)
    assert outcomes.get("error", 0) > 0


ENTRY_NAMES = st.one_of(
    st.sampled_from(["card.json", "policy.pth", "data", "ensemble.json", "../../etc/x", "/abs", "a/../card.json"]),
    st.text(min_size=1, max_size=12),
)


def test_fuzz_entry_names_and_sizes(worker: Worker, tmp_path: Path, model: Path) -> None:
    entries = _entries(model)
    outcomes: dict[str, int] = {}
    path = tmp_path / "entries.zip"
    tried = [0]

    @fuzz_settings(40)
    @given(
        drop=st.sets(st.sampled_from([n for n, _ in entries]), max_size=2),
        extra=st.lists(
            st.tuples(ENTRY_NAMES, st.integers(0, 1 << 16), st.sampled_from([b" ", b"\x00", b"["])), max_size=4
        ),
        many=st.sampled_from([0, 0, 0, 65, 500]),
    )
    def fuzz(drop: set[str], extra: list[tuple[str, int, bytes]], many: int) -> None:
        tried[0] += 1
        kept = [(n, b) for n, b in entries if n not in drop]
        added = [(name, fill * size) for name, size, fill in extra] + [(f"e{i}", b"") for i in range(many)]
        path.write_bytes(_zip(kept + added))
        case = {"kind": "entries", "drop": sorted(drop), "extra": [(n, s) for n, s, _ in extra], "many": many}
        _check(worker, path, case, outcomes)

    fuzz()
    _record("fuzz_model_zips[entries]", tried[0], outcomes)
    assert outcomes.get("error", 0) > 0


def test_fuzz_zip_bytes(worker: Worker, tmp_path: Path, model: Path) -> None:
    data = model.read_bytes()
    outcomes: dict[str, int] = {}
    path = tmp_path / "bytes.zip"
    tried = [0]

    @fuzz_settings(40)
    @given(edits=mutations(len(data)))
    def fuzz(edits: list[tuple[Any, ...]]) -> None:
        tried[0] += 1
        path.write_bytes(mutate(data, edits))
        _check(worker, path, {"kind": "bytes", "edits": repr(edits)[:300]}, outcomes)

    fuzz()
    _record("fuzz_model_zips[bytes]", tried[0], outcomes)
    assert outcomes.get("error", 0) > 0
