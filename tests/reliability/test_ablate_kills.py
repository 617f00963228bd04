"""``demo-rl ablate`` killed with SIGKILL in the middle of a cell, then run again with the same command.

The finished cells must be kept as they were (not run again, their files untouched) and the interrupted cell must
resume from its last checkpoint (its committed checkpoints untouched, its logs without gaps or duplicates); the
slow variant kills at random points of the whole ablation and compares the interrupted cell with the same cell of
an uninterrupted ablation.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import torch as th

from demo_rl.policies.loader import load_policy
from tests.reliability.helpers import (
    cli_env,
    committed_checkpoints,
    log_steps,
    record_figures,
    run_cli,
    sha256,
    start_cli,
)

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")

STEPS = 768
ROLLOUT = 64
PIPELINE = """
name: tiny-kill
vehicle: car
seeds: {seeds}
steps: {steps}
curriculum: {curriculum}
finetune:
  checkpoint_every: 64
  stall_timeout_s: 1.0
  ppo: {{n_envs: 2, n_steps: 32, batch_size: 32, n_epochs: 2, net_arch: [16, 16]}}
evaluation: {{maps: [C], random_maps: 1, difficulty: 0.1, seed: 20000000, curve_every: 256, curve_episodes: 1,
             time_limit_s: 5.0}}
arms:
  - {{name: ppo}}
"""
CURRICULUM = """
lessons:
  - {name: a, difficulty: 0.0, completion: {measure: reward, threshold: -100, min_lesson_length: 3}}
  - {name: b, difficulty: 0.2}
"""


def _pipeline(folder: Path, seeds: list[int]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "cur.yaml").write_text(CURRICULUM)
    p = folder / "pipeline.yaml"
    p.write_text(PIPELINE.format(seeds=seeds, steps=STEPS, curriculum=folder / "cur.yaml"))
    return p


def _cell(runs: Path, seed: int) -> Path:
    return runs / "ppo" / f"seed_{seed}"


def _snapshot(folder: Path) -> dict[str, tuple[int, str]]:
    """Every file under ``folder``: (mtime_ns, sha256)."""
    return {
        str(p.relative_to(folder)): (p.stat().st_mtime_ns, sha256(p)) for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _wait(predicate: Callable[[], bool], proc: subprocess.Popen[str], timeout: float = 240.0) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            pytest.fail(f"the ablation ended (exit {proc.returncode}) before the kill point")
        if time.monotonic() - t0 > timeout:
            pytest.fail("timed out waiting for the kill point")
        time.sleep(0.005)


def _kill(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def _pair(zip_path: Path) -> str:
    """The digest of a checkpoint: its zip and its .json."""
    return sha256(zip_path) + sha256(zip_path.with_suffix(".json"))


def _assert_cell_logs(cell: Path) -> None:
    steps = log_steps(cell / "finetune")
    rollouts = list(range(ROLLOUT, STEPS + 1, ROLLOUT))
    assert steps["progress.csv"] == steps["progress.jsonl"] == rollouts, steps
    assert steps["eval.csv"] == list(range(0, STEPS + 1, 256)), steps["eval.csv"]
    assert set(committed_checkpoints(cell / "finetune")) == set(rollouts)


def test_ablate_killed_mid_cell_keeps_finished_cells_and_resumes(tmp_path: Path) -> None:
    pipeline = _pipeline(tmp_path / "in", [0, 1])
    runs = tmp_path / "runs"
    proc = start_cli("ablate", str(pipeline), "--out", str(runs))
    first, second = _cell(runs, 0), _cell(runs, 1)
    _wait(lambda: (first / "cell.json").exists() and len(committed_checkpoints(second / "finetune")) >= 2, proc)
    _kill(proc)
    assert not (second / "cell.json").exists(), "the kill came too late: the second cell had finished"
    finished = _snapshot(first)
    kept = {s: _pair(z) for s, z in committed_checkpoints(second / "finetune").items()}
    r = run_cli("ablate", str(pipeline), "--out", str(runs))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "2 cells (1 arms, seeds [0, 1]), 1 to run" in r.stdout
    assert _snapshot(first) == finished  # the finished cell was skipped: not one byte or mtime changed
    now = committed_checkpoints(second / "finetune")
    assert {s: _pair(now[s]) for s in kept} == kept  # resumed, not restarted
    _assert_cell_logs(second)
    assert json.loads((second / "cell.json").read_text())["seed"] == 1
    assert (runs / "report.md").exists()
    record_figures("ablate_kill", kills_survived=1, finished_cells_kept=1, checkpoints_kept=len(kept), bytes_lost=0)


@pytest.mark.slow
def test_ablate_killed_at_random_points_matches_an_uninterrupted_ablation(tmp_path: Path) -> None:
    """Five kills at random times across a two-cell ablation; the second cell then equals the same cell of an
    uninterrupted one-cell ablation (same arm and seed): weights, logs and evaluation."""
    rng = random.Random(7)
    pipeline = _pipeline(tmp_path / "in", [0, 1])
    runs = tmp_path / "runs"
    kills, lost = 0, 0
    seen: dict[str, str] = {}
    for _ in range(5):
        proc = start_cli("ablate", str(pipeline), "--out", str(runs))
        time.sleep(rng.uniform(2.0, 9.0))
        if proc.poll() is not None:
            break
        _kill(proc)
        kills += 1
        for cell in (_cell(runs, 0), _cell(runs, 1)):
            for step, z in committed_checkpoints(cell / "finetune").items():
                key = f"{cell.name}/{step}"
                lost += int(seen.setdefault(key, _pair(z)) != _pair(z))
            if (cell / "cell.json").exists():
                seen.setdefault(f"{cell.name}/cell.json", sha256(cell / "cell.json"))
    r = run_cli("ablate", str(pipeline), "--out", str(runs))
    assert r.returncode == 0, r.stderr[-3000:]
    for key, digest in seen.items():
        cell_name, what = key.split("/")
        cell = runs / "ppo" / cell_name
        path = cell / "cell.json" if what == "cell.json" else cell / "finetune" / "checkpoints" / f"step_{what}.zip"
        lost += int((sha256(path) if what == "cell.json" else _pair(path)) != digest)
    assert lost == 0
    reference = tmp_path / "reference"
    r = run_cli("ablate", str(_pipeline(tmp_path / "in-ref", [1])), "--out", str(reference))
    assert r.returncode == 0, r.stderr[-3000:]
    mine, theirs = _cell(runs, 1), _cell(reference, 1)
    for cell in (mine, _cell(runs, 0)):
        _assert_cell_logs(cell)
    a = load_policy(mine / "finetune" / "model.zip").policy.state_dict()
    b = load_policy(theirs / "finetune" / "model.zip").policy.state_dict()
    assert all(th.equal(a[k], b[k]) for k in a)
    assert json.loads((mine / "eval.json").read_text()) == json.loads((theirs / "eval.json").read_text())
    record_figures("ablate_random_kills", kills_survived=kills, bytes_lost=lost, files_checked=len(seen))


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie nobody reaps counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_pool_workers_exit_when_the_ablation_is_killed(tmp_path: Path) -> None:
    """A process pool's worker outlives a parent killed with SIGKILL; ``exit_with_parent`` (the pool's
    initializer) ends it, so that it cannot go on writing a cell that the rerun resumes. Found by this file's kill
    tests with ``--workers 2``: both workers trained on for minutes after the kill."""
    parent = f"""
import subprocess, sys, time
child = subprocess.Popen([sys.executable, "-c", {WORKER!r}, str(__import__("os").getpid())])
print(child.pid, flush=True)
time.sleep(600)
"""
    proc = subprocess.Popen(
        [sys.executable, "-c", parent], stdout=subprocess.PIPE, text=True, env=cli_env(), cwd=tmp_path
    )
    assert proc.stdout is not None
    worker = int(proc.stdout.readline())
    time.sleep(1.5)  # the worker's imports
    assert _alive(worker)
    _kill(proc)
    t0 = time.monotonic()
    while _alive(worker) and time.monotonic() - t0 < 20:
        time.sleep(0.1)
    alive = _alive(worker)
    if alive:
        os.kill(worker, signal.SIGKILL)
    assert not alive, "the worker outlived its killed parent"


WORKER = """
import sys, time
from demo_rl.ablate.runner import exit_with_parent
exit_with_parent(int(sys.argv[1]), interval_s=0.1)
time.sleep(600)
"""
