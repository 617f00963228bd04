"""Helpers of the fault and fuzz tests: the CLI as a subprocess, file-size limits, log checks, figures."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
"""The checkout under test: subprocesses import demo_rl from here (not from an installed copy)."""


def cli_env() -> dict[str, str]:
    """The environment of a ``python -m demo_rl`` subprocess: this checkout first on the path, one thread."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("MKL_NUM_THREADS", "1")
    env["MPLBACKEND"] = "Agg"
    return env


def file_size_limit(limit: int) -> Callable[[], None]:
    """A ``preexec_fn`` capping every file the child writes at ``limit`` bytes (``prlimit --fsize``): a write
    past it fails with EFBIG, as on a full disk. SIGXFSZ is ignored so the write fails instead of killing the
    child (Python ignores it anyway; the C libraries must not see the default action either)."""

    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def demo_rl_command(*args: str) -> list[str]:
    """``python -m demo_rl ARGS``."""
    return [sys.executable, "-m", "demo_rl", *args]


def run_cli(
    *args: str, timeout: float = 300, preexec_fn: Callable[[], None] | None = None, cwd: Path | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m demo_rl ARGS`` to completion."""
    return subprocess.run(
        demo_rl_command(*args),
        capture_output=True,
        text=True,
        timeout=timeout,
        env=cli_env(),
        cwd=cwd or REPO,
        preexec_fn=preexec_fn,
    )


def start_cli(*args: str, cwd: Path | None = None) -> subprocess.Popen[str]:
    """Start ``python -m demo_rl ARGS`` (output to /dev/null: a killed child must not block on a full pipe)."""
    return subprocess.Popen(
        demo_rl_command(*args),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        text=True,
        env=cli_env(),
        cwd=cwd or REPO,
    )


def assert_one_error_line(result: subprocess.CompletedProcess[str], *needles: str) -> str:
    """The CLI failed cleanly: exit code 1, no traceback, exactly one ``error: ...`` line on stderr, which
    contains every needle; returns that line."""
    assert result.returncode == 1, (result.returncode, result.stdout[-2000:], result.stderr[-4000:])
    assert "Traceback" not in result.stderr, result.stderr[-4000:]
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr[-4000:]
    for needle in needles:
        assert needle in errors[0], errors[0]
    return errors[0]


def sha256(path: Path) -> str:
    """SHA-256 of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def committed_checkpoints(run_dir: Path) -> dict[int, Path]:
    """The run's checkpoints that count (a zip with its .json), by step."""
    ck = run_dir / "checkpoints"
    if not ck.is_dir():
        return {}
    return {int(z.stem.split("_")[1]): z for z in ck.glob("step_*.zip") if z.with_suffix(".json").exists()}


def log_steps(run_dir: Path) -> dict[str, list[int]]:
    """The ``steps`` column of progress.csv, progress.jsonl and eval.csv (those that exist)."""
    out: dict[str, list[int]] = {}
    for name in ("progress.csv", "eval.csv"):
        p = run_dir / name
        if p.exists():
            with open(p, newline="") as f:
                out[name] = [int(row["steps"]) for row in csv.DictReader(f)]
    p = run_dir / "progress.jsonl"
    if p.exists():
        out["progress.jsonl"] = [int(json.loads(line)["steps"]) for line in p.read_text().splitlines()]
    return out


def csv_rows(path: Path, drop: Sequence[str] = ()) -> list[dict[str, str]]:
    """The rows of a CSV file without the columns ``drop`` (e.g. wall-clock ones)."""
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(f)]


def record_figures(name: str, **figures: Any) -> None:
    """Append one test's figures (cases tried, kills survived, bytes lost) as a JSON line to the file named by
    ``DEMO_RL_RELIABILITY_REPORT``, if set (docs/reliability.md quotes them); also print them (``pytest -s``)."""
    line = json.dumps({"test": name, **figures}, sort_keys=True)
    print(line)
    target = os.environ.get("DEMO_RL_RELIABILITY_REPORT")
    if target:
        with open(target, "a") as f:
            f.write(line + "\n")
