"""A full disk while writing: recording, ``demos generate``, fine-tuning checkpoints and evaluation outputs.

The disk is filled with a file-size limit (``RLIMIT_FSIZE``, what ``prlimit --fsize=N`` sets; SIGXFSZ ignored):
a write past N bytes fails with EFBIG as on a full disk, in any file the command writes. Every case must end with
one ``error: ...`` line that says so and a non-zero exit (or, for the writer's API, one ``DemoFileError``), and
leave every earlier episode and the previous checkpoint whole: 0 bytes lost.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from demo_rl.data import load_demos, validate
from demo_rl.policies.loader import load_policy
from tests.reliability.helpers import (
    REPO,
    assert_one_error_line,
    cli_env,
    committed_checkpoints,
    file_size_limit,
    log_steps,
    record_figures,
    run_cli,
)

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="needs RLIMIT_FSIZE")

WRITER_CHILD = textwrap.dedent(
    """
    import json, resource, signal, sys
    from pathlib import Path
    import numpy as np
    from demo_rl.data import DemoWriter
    from demo_rl.data.testing import synthetic_metadata, write_episode
    from demo_rl.errors import DemoRLError

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    folder, atomic, limits = Path(sys.argv[1]), sys.argv[2] == "atomic", json.loads(sys.argv[3])
    unlimited = resource.getrlimit(resource.RLIMIT_FSIZE)
    for limit in limits:
        path = folder / f"limit_{limit}.h5"
        committed, error = 0, None
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, unlimited[1]))
        try:
            with DemoWriter(path, synthetic_metadata(info_keys=("time_s",)), atomic=atomic) as w:
                while committed < 200:
                    write_episode(w, np.random.default_rng(committed), steps=12, success=committed % 2 == 0)
                    committed += 1
        except DemoRLError as exc:
            error = f"{type(exc).__name__}: {exc}"
        except Exception as exc:  # anything else is a bug the parent reports
            error = f"UNCLEAN {type(exc).__name__}: {exc}"
        resource.setrlimit(resource.RLIMIT_FSIZE, unlimited)
        print(json.dumps({"limit": limit, "path": str(path), "committed": committed, "error": error}), flush=True)
    """
)


def _reference_episodes(path: Path, n: int) -> list[dict[str, np.ndarray]]:
    """The first ``n`` episodes the writer child writes, written here without a limit."""
    from demo_rl.data import DemoWriter
    from demo_rl.data.testing import synthetic_metadata, write_episode

    with DemoWriter(path, synthetic_metadata(info_keys=("time_s",))) as w:
        for i in range(n):
            write_episode(w, np.random.default_rng(i), steps=12, success=i % 2 == 0)
    return [_arrays(ep) for ep in load_demos(path).episodes]


def _arrays(ep: object) -> dict[str, np.ndarray]:
    names = ("observations", "actions", "rewards", "terminations", "truncations", "key_states")
    return {k: np.asarray(getattr(ep, k)) for k in names}


def _lost_bytes(path: Path, reference: list[dict[str, np.ndarray]], expected: int) -> int:
    """Bytes of the first ``expected`` episodes that are missing from or differ in the file at ``path``."""
    episodes = [_arrays(ep) for ep in validate(path).episodes]
    lost = 0
    for i in range(expected):
        want = reference[i]
        got = episodes[i] if i < len(episodes) else None
        for k, v in want.items():
            if got is None or not np.array_equal(got[k], v):
                lost += v.nbytes
    return lost


@pytest.mark.parametrize("mode", ["atomic", "in-place"])
def test_demo_writer_at_every_file_size_limit(tmp_path: Path, mode: str) -> None:
    """The recorder's writer (``DemoWriter``) under 40 file-size limits from 1 kB to 160 kB, committing
    episodes until the disk is "full": one DemoFileError saying so, and the file holds every committed episode
    exactly (the atomic commit leaves the previous file; the in-place one an incomplete group readers skip)."""
    limits = [1024 * k for k in range(1, 161, 4)]
    child = subprocess.run(
        [sys.executable, "-c", WRITER_CHILD, str(tmp_path), mode, json.dumps(limits)],
        capture_output=True,
        text=True,
        timeout=300,
        env=cli_env(),
        cwd=REPO,
    )
    assert child.returncode == 0, child.stderr[-3000:]
    cases = [json.loads(line) for line in child.stdout.splitlines()]
    assert [c["limit"] for c in cases] == limits
    reference = _reference_episodes(tmp_path / "reference.h5", max(c["committed"] for c in cases) + 1)
    lost = committed_total = 0
    for case in cases:
        error = case["error"]
        assert error is not None and not error.startswith("UNCLEAN"), case
        assert error.startswith("DemoFileError: ") and "\n" not in error, case
        if case["committed"] == 0 and not Path(case["path"]).exists():
            continue  # not even the empty file fitted; nothing to keep
        assert "no space left" in error and "File too large" in error, case
        if case["committed"]:
            assert f"keeps its {case['committed']} earlier episode(s)" in error, case
        assert validate(case["path"]).num_episodes == case["committed"], case
        lost += _lost_bytes(Path(case["path"]), reference, case["committed"])
        committed_total += case["committed"]
    assert lost == 0
    assert max(c["committed"] for c in cases) >= 4  # the limits spanned files from none to several episodes
    record_figures(
        f"full_disk_writer[{mode}]", limits_tried=len(limits), episodes_committed=committed_total, bytes_lost=lost
    )


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Five scripted episodes written without a limit (the reference; also compiles numba's kernels once)."""
    path = tmp_path_factory.mktemp("gen") / "reference.h5"
    r = run_cli("demos", "generate", "--out", str(path), "--episodes", "5", "--difficulty", "0.1", "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    return path


@pytest.mark.parametrize("in_place", [False, True])
def test_demos_generate_on_a_full_disk(tmp_path: Path, generated: Path, in_place: bool) -> None:
    out = tmp_path / "gen.h5"
    args = ["demos", "generate", "--out", str(out), "--episodes", "5", "--difficulty", "0.1", "--no-progress"]
    r = run_cli(*args, *(["--in-place"] if in_place else []), preexec_fn=file_size_limit(110_000))
    line = assert_one_error_line(r, "no space left", "File too large", str(out))
    demos = validate(out)
    assert 1 <= demos.num_episodes < 5, line
    assert f"keeps its {demos.num_episodes} earlier episode(s)" in line
    reference = [_arrays(ep) for ep in load_demos(generated).episodes]
    lost = _lost_bytes(out, reference, demos.num_episodes)
    assert lost == 0
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]  # no working copy left behind
    # With room again, --append completes the file as an uninterrupted run would have.
    r = run_cli(*args[:-1], "--append", "--episodes", str(5 - demos.num_episodes), "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    assert _lost_bytes(out, reference, 5) == 0
    record_figures(
        f"full_disk_generate[{'in-place' if in_place else 'atomic'}]",
        episodes_kept=demos.num_episodes,
        bytes_lost=lost,
    )


FT_CONFIG = """
seed: 2
checkpoint_every: 64
stall_timeout_s: 1.0
ppo: {n_envs: 2, n_steps: 32, batch_size: 32, n_epochs: 2, net_arch: [16, 16], torch_threads: 1}
"""


def test_finetune_checkpoint_on_a_full_disk(tmp_path: Path) -> None:
    """The checkpoint zip (29 kB) does not fit under a 20 kB limit: one line naming it and the checkpoint kept;
    the previous checkpoint still loads, nothing half-written is left; with room again ``--resume`` finishes."""
    (tmp_path / "ft.yaml").write_text(FT_CONFIG)
    run = tmp_path / "run"
    args = ["finetune", "--out", str(run), "--config", str(tmp_path / "ft.yaml"), "--difficulty", "0.1"]
    r = run_cli(*args, "--steps", "128", "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    before = {s: (z.read_bytes(), z.with_suffix(".json").read_bytes()) for s, z in committed_checkpoints(run).items()}
    r = run_cli(*args, "--steps", "256", "--resume", "--no-progress", preexec_fn=file_size_limit(20_000))
    assert_one_error_line(
        r, "no space left writing", "step_192.zip", "File too large", "checkpoint of step 128 is kept"
    )
    after = committed_checkpoints(run)
    assert {s: (z.read_bytes(), z.with_suffix(".json").read_bytes()) for s, z in after.items()} == before
    load_policy(after[128])
    assert not list((run / "checkpoints").glob(".*"))  # no temporary file of the failed write
    r = run_cli(*args, "--steps", "256", "--resume", "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    assert log_steps(run)["progress.jsonl"] == [64, 128, 192, 256]
    record_figures("full_disk_checkpoint", previous_checkpoint_loads=True, bytes_lost=0)


def test_evaluate_outputs_on_a_full_disk(tmp_path: Path) -> None:
    """``--json`` replaces the previous results file atomically (a full disk leaves it whole) and ``--plot``
    leaves no partial picture; both end with one line."""
    results = tmp_path / "results.json"
    r = run_cli("evaluate", "--agent", "heuristic", "--maps", "A", "--json", str(results), "--quiet")
    assert r.returncode == 0, r.stderr[-3000:]
    previous = results.read_bytes()
    r = run_cli(
        "evaluate", "--agent", "heuristic", "--maps", "A", "--json", str(results), "--quiet",
        preexec_fn=file_size_limit(1000),
    )  # fmt: skip
    assert_one_error_line(r, "no space left writing", str(results), "the table above has the results")
    assert "A " in r.stdout  # the table was printed before the JSON was written
    assert results.read_bytes() == previous and json.loads(previous)
    plots = tmp_path / "plots"
    r = run_cli(
        "evaluate", "--agent", "heuristic", "--maps", "A", "--plot", str(plots), "--quiet",
        preexec_fn=file_size_limit(20_000),
    )  # fmt: skip
    assert_one_error_line(r, "no space left writing", "A_heuristic.png")
    assert not list(plots.iterdir())  # neither a truncated PNG nor its temporary file
    record_figures("full_disk_evaluate", outputs=2, previous_results_kept=True, bytes_lost=0)


def test_a_full_disk_anywhere_else_is_one_line(tmp_path: Path) -> None:
    """A write no command handles itself: numba's JIT cache (a fresh cache folder, so every kernel is compiled and
    saved) does not fit; the CLI still ends with one line instead of numba's traceback. Found by the
    ``demos generate`` case above on a fresh checkout."""
    env_cache = tmp_path / "numba-cache"
    env_cache.mkdir()
    r = subprocess.run(
        [sys.executable, "-m", "demo_rl", "demos", "generate", "--out", str(tmp_path / "x.h5"), "--episodes", "1",
         "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**cli_env(), "NUMBA_CACHE_DIR": str(env_cache)},
        cwd=REPO,
        preexec_fn=file_size_limit(20_000),
    )  # fmt: skip
    assert_one_error_line(r, "no space left", "File too large")


RECORDER_CHILD = textwrap.dedent(
    """
    import json, resource, signal, sys, threading, time
    from pathlib import Path
    from demo_rl.errors import DemoRLError
    from demo_rl.record.config import RecorderConfig
    from demo_rl.record.recorder import run_recorder
    from tests.record.conftest import TINY_MAP
    from tests.record.test_keybridge import FakePage

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    out, limit, episodes = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    (out.parent / "tiny.json").write_text(json.dumps(TINY_MAP))
    pages = []

    def ready(rec):
        def drive():  # a page that holds W: every episode reaches the goal and is written
            bridge = rec.session.bridge
            page = FakePage(bridge, bridge.new_token("full-disk test"), heartbeat_s=0.1)
            pages.append(page)
            while bridge.driver != page.token:
                time.sleep(0.01)
            page.send("keys", ["KeyW"])
        threading.Thread(target=drive, daemon=True).start()

    if limit:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    cfg = RecorderConfig(out=out, port=0, seed=3, participant="t", time_limit_s=60.0, map=str(out.parent / "tiny.json"),
                         max_episodes=episodes, start_recording=True)
    try:
        summary = run_recorder(cfg, on_ready=ready)
    except DemoRLError as exc:  # what demo_rl.cli.app.main prints
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(1)
    print(summary.episodes_written)
    """
)


@pytest.mark.slow
def test_recorder_on_a_full_disk(tmp_path: Path) -> None:
    """The recording loop itself (viser server, key bridge, a page holding W) with a file that has room for no
    more episode: the session ends with one error line and a non-zero exit; the earlier episode is intact."""
    out = tmp_path / "rec.h5"

    def record(limit: int, episodes: int) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-c", RECORDER_CHILD, str(out), str(limit), str(episodes)],
            capture_output=True,
            text=True,
            timeout=180,
            env=cli_env(),
            cwd=REPO,
        )

    first = record(0, 1)
    assert first.returncode == 0 and first.stdout.strip() == "1", first.stderr[-3000:]
    before = [_arrays(ep) for ep in load_demos(out).episodes]
    r = record(out.stat().st_size + 4096, 3)
    line = assert_one_error_line(r, "no space left to write the episode", "keeps its 1 earlier episode(s)")
    assert _lost_bytes(out, before, 1) == 0 and validate(out).num_episodes == 1, line
    record_figures("full_disk_recorder", episodes_kept=1, bytes_lost=0)
