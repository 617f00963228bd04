"""Crash safety: a recorder killed with SIGKILL leaves a valid file with every finished episode."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from demo_rl.data import DemoWriter, load_demos, validate
from demo_rl.data.testing import synthetic_metadata, write_episode

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")

MID_EPISODE_CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from demo_rl.data import DemoWriter
    from demo_rl.data.testing import synthetic_metadata, write_episode

    rng = np.random.default_rng(0)
    w = DemoWriter(sys.argv[1], synthetic_metadata())
    for _ in range(3):
        write_episode(w, rng, steps=20)
    w.begin_episode(np.zeros(22), map_spec="A", driver="human")
    for _ in range(5):
        w.add_step([1.0, 0.0], np.zeros(22), 0.0, False, False, keys=[1, 0, 0, 0])
    print("READY", flush=True)
    time.sleep(60)
    """
)

HOT_WRITER_CHILD = textwrap.dedent(
    """
    import sys
    import numpy as np
    from demo_rl.data import DemoWriter
    from demo_rl.data.testing import synthetic_metadata, write_episode

    rng = np.random.default_rng(int(sys.argv[2]))
    w = DemoWriter(sys.argv[1], synthetic_metadata())
    print("READY", flush=True)
    while True:  # tiny episodes: the process spends most of its time inside end_episode()
        write_episode(w, rng, steps=int(rng.integers(1, 3)))
    """
)


def _start(code: str, *args: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", code, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if line.strip() != "READY":
        proc.kill()
        raise AssertionError(f"child failed: {line}{proc.communicate()[1]}")
    return proc


def _kill(proc: subprocess.Popen[str]) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    proc.communicate()


def test_sigkill_mid_episode_keeps_finished_episodes(tmp_path: Path) -> None:
    path = tmp_path / "killed.h5"
    _kill(_start(MID_EPISODE_CHILD, str(path)))
    demos = validate(path)
    assert demos.num_episodes == 3 and demos.num_steps == 60 and demos.skipped_incomplete == 0
    assert not list(tmp_path.glob(".*.partial"))
    with DemoWriter(path, synthetic_metadata()) as w:  # recording can resume in the same file
        assert w.episodes_written == 3
        write_episode(w, np.random.default_rng(1), steps=4)
    assert load_demos(path).num_episodes == 4


@pytest.mark.slow
def test_sigkill_during_writes_never_damages_the_file(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    for trial in range(25):
        path = tmp_path / f"hot{trial}.h5"
        proc = _start(HOT_WRITER_CHILD, str(path), str(trial))
        time.sleep(float(rng.uniform(0.05, 0.6)))
        _kill(proc)
        demos = validate(path)
        with DemoWriter(path, synthetic_metadata()) as w:  # removes a stale working copy, appends
            assert w.episodes_written == demos.num_episodes
            write_episode(w, np.random.default_rng(trial), steps=2)
        assert validate(path).num_episodes == demos.num_episodes + 1
        assert not list(tmp_path.glob(".*.partial"))
