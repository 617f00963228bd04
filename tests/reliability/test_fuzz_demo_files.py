"""Fuzzing a valid demo file with bit flips, truncations and overwritten blocks, through ``demo-rl demos
validate`` and pretraining (its loader, then ``demo-rl pretrain --method bc`` on what still loads).

Offsets are drawn over the whole file and, more often, over its first and last 4 kB (the superblock and the
HDF5 metadata a reader parses first). Every case must end with a result or one clean error, never a traceback,
a hang or a crash; the cases run in a worker process (:mod:`fuzz_worker`), so a segfault in HDF5 fails the case
instead of killing pytest.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from demo_rl.pretrain.testing import write_scripted_demos
from tests.reliability.fuzz_worker import Worker
from tests.reliability.fuzzing import check_clean, fuzz_settings
from tests.reliability.helpers import record_figures


@pytest.fixture(scope="module")
def demo_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A small valid car demo file (2 scripted episodes of at most 40 steps on map C)."""
    path = write_scripted_demos(tmp_path_factory.mktemp("demo") / "base.h5", "car", episodes=2, max_steps=40)
    return path.read_bytes()


@st.composite
def offsets(draw: st.DrawFn, size: int) -> int:
    region = draw(st.sampled_from(["head", "tail", "any"]))
    if region == "head":
        return draw(st.integers(0, min(4095, size - 1)))
    if region == "tail":
        return draw(st.integers(max(0, size - 4096), size - 1))
    return draw(st.integers(0, size - 1))


@st.composite
def mutations(draw: st.DrawFn, size: int) -> list[tuple[Any, ...]]:
    """1–3 edits: ("flip", offset, bit), ("truncate", length), ("zero" | "random", offset, bytes)."""
    edits: list[tuple[Any, ...]] = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["flip", "flip", "flip", "truncate", "zero", "random"]))
        if kind == "flip":
            edits.extend(("flip", draw(offsets(size)), draw(st.integers(0, 7))) for _ in range(draw(st.integers(1, 8))))
        elif kind == "truncate":
            edits.append(("truncate", draw(st.integers(0, size - 1))))
        else:
            n = draw(st.integers(1, 512))
            edits.append(
                (kind, draw(offsets(size)), draw(st.binary(min_size=n, max_size=n)) if kind == "random" else n)
            )
    return edits


def mutate(data: bytes, edits: list[tuple[Any, ...]]) -> bytes:
    """``data`` with ``edits`` applied in order."""
    buf = bytearray(data)
    for edit in edits:
        if edit[0] == "truncate":
            del buf[edit[1] :]
        elif not buf:
            continue
        elif edit[0] == "flip":
            buf[edit[1] % len(buf)] ^= 1 << edit[2]
        elif edit[0] == "zero":
            start = edit[1] % len(buf)
            buf[start : start + edit[2]] = bytes(len(buf[start : start + edit[2]]))
        else:
            start = edit[1] % len(buf)
            block = edit[2][: len(buf) - start]
            buf[start : start + len(block)] = block
    return bytes(buf)


def empty_heap_entry(data: bytes) -> list[tuple[Any, ...]]:
    """The edit that hung HDF5: the header of the second object of the first global heap collection zeroed (its
    index and the low byte of its size), which makes it a free-space entry of size 0."""
    at = data.find(b"GCOL")
    first = at + 16
    size = int.from_bytes(data[first + 8 : first + 16], "little")
    return [("zero", first + 16 + (size + 7) // 8 * 8, 9)]


def _run(worker: Worker, tmp_path: Path, data: bytes, examples: int, slow: bool) -> dict[str, int]:
    outcomes: dict[str, int] = {}
    tried = [0]
    path = tmp_path / "fuzz.h5"
    path.write_bytes(mutate(data, empty_heap_entry(data)))  # the bug this fuzzer found: always tried first
    tried[0] += 1
    for kind in ("demos_validate", "pretrain"):
        answer = worker.run({"kind": kind, "path": str(path)})
        check_clean(answer, {"kind": kind, "edits": "empty heap entry"}, outcomes)
        assert "global heap" in answer["detail"], answer

    @fuzz_settings(examples, slow=slow)
    @given(edits=mutations(len(data)))
    def fuzz(edits: list[tuple[Any, ...]]) -> None:
        tried[0] += 1
        path.write_bytes(mutate(data, edits))
        for kind in ("demos_validate", "pretrain"):
            case = {"kind": kind, "path": str(path)}
            check_clean(worker.run(case), {**case, "edits": repr(edits)[:500]}, outcomes)

    fuzz()
    record_figures(f"fuzz_demo_files[{'slow' if slow else 'default'}]", files=tried[0], outcomes=outcomes)
    return outcomes


def test_fuzz_demo_files(worker: Worker, tmp_path: Path, demo_bytes: bytes) -> None:
    # the unmodified file validates and pretrains: the fuzzer starts from a good file
    (tmp_path / "good.h5").write_bytes(demo_bytes)
    for kind in ("demos_validate", "pretrain"):
        answer = worker.run({"kind": kind, "path": str(tmp_path / "good.h5")})
        assert answer["outcome"] == "ok", (kind, answer)
    outcomes = _run(worker, tmp_path, demo_bytes, 60, slow=False)
    assert outcomes.get("error", 0) > 0


@pytest.mark.slow
def test_fuzz_demo_files_long(worker: Worker, tmp_path: Path, demo_bytes: bytes) -> None:
    _run(worker, tmp_path, demo_bytes, 600, slow=True)


def _past_last_episode(path: Path) -> int:
    """The first byte after the last episode's datasets: what follows is its attributes, the heaps holding its
    map and the root's counters, written last (where issue 34 flipped bytes that ``validate`` called OK)."""
    import h5py

    with h5py.File(path) as f:
        last = f[f"episode_{int(f.attrs['total_episodes']) - 1}"]
        ends = []
        last.visititems(
            lambda _, obj: (
                ends.append(obj.id.get_chunk_info(0).byte_offset + obj.id.get_chunk_info(0).size)
                if isinstance(obj, h5py.Dataset) and obj.chunks and obj.id.get_num_chunks()
                else None
            )
        )
    return max(ends)


@st.composite
def tail_edits(draw: st.DrawFn, start: int, size: int) -> list[tuple[Any, ...]]:
    """1–8 bit flips, or a zeroed or random block, past the last episode's datasets."""
    if draw(st.booleans()):
        n = draw(st.integers(1, 8))
        return [("flip", draw(st.integers(start, size - 1)), draw(st.integers(0, 7))) for _ in range(n)]
    n = draw(st.integers(1, 64))
    at = draw(st.integers(start, size - 1))
    return [("random", at, draw(st.binary(min_size=n, max_size=n)))] if draw(st.booleans()) else [("zero", at, n)]


def test_fuzz_bytes_past_the_last_episode_are_never_ok_with_fewer_episodes(
    worker: Worker, tmp_path: Path, demo_bytes: bytes
) -> None:
    """Damage there is an error, or (bytes nobody reads, a digit of a stored map) OK with the file's own
    counts: never OK with an episode quietly dropped."""
    good = tmp_path / "good.h5"
    good.write_bytes(demo_bytes)
    expected = worker.run({"kind": "demos_validate", "path": str(good)})
    assert expected["outcome"] == "ok" and expected["detail"].startswith("OK: 2 episodes"), expected
    start = _past_last_episode(good)
    path = tmp_path / "tail.h5"
    outcomes: dict[str, int] = {}
    tried = [0]

    @fuzz_settings(60)
    @given(edits=tail_edits(start, len(demo_bytes)))
    def fuzz(edits: list[tuple[Any, ...]]) -> None:
        tried[0] += 1
        path.write_bytes(mutate(demo_bytes, edits))
        case = {"kind": "demos_validate", "path": str(path), "edits": repr(edits)[:500]}
        answer = worker.run({"kind": "demos_validate", "path": str(path)})
        check_clean(answer, case, outcomes)
        if answer["outcome"] == "ok":
            assert answer["detail"] == expected["detail"], (case, answer)

    fuzz()
    record_figures(
        "fuzz_demo_files[past the last episode]", files=tried[0], region=len(demo_bytes) - start, outcomes=outcomes
    )
    assert outcomes.get("error", 0) > 0
