"""A fuzzing worker: a separate process that runs one case at a time for the fuzz tests.

The fuzz tests generate cases with hypothesis in the pytest process and send them here, one JSON line per case
on stdin; the worker answers one JSON line on stdout. A case that crashes the interpreter (a segfault in HDF5,
numba or pymunk) or hangs then ends this process, not pytest's, and the test reports the case (:class:`Worker`
restarts the process for the next one).

Kinds of case:

* ``maps_check``: ``demo-rl maps check FILE`` (through :func:`demo_rl.cli.app.main`, stderr captured);
* ``gym_make``: ``gym.make(ENV_ID, map=FILE)``, a reset and a few steps;
* ``demos_validate``: ``demo-rl demos validate FILE``;
* ``pretrain``: the pretraining loader of a demo file (:func:`demo_rl.pretrain.dataset.load_demo_arrays`) and, if
  it loads, ``demo-rl pretrain --method bc`` on it with one epoch;
* ``model_load``: the agent loader of a model or ensemble zip (:func:`demo_rl.policies.ensemble.load_model`, what
  every command that loads an agent calls), answered with the seconds it took and the worker's peak memory.

Each answer is ``{"outcome": "ok" | "error" | "unclean", "detail": ...}``: "error" is a clean failure (a
:class:`~demo_rl.errors.DemoRLError`, or from the CLI exit code 1 with exactly one ``error:`` line and no
traceback); "unclean" is anything else (another exception, a traceback, several lines).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import select
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any

PRETRAIN_CONFIG = "bc: {epochs: 1, batch_size: 16}\neval_maps: []\n"


def _cli(args: list[str]) -> dict[str, Any]:
    from demo_rl.cli.app import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(args)
        except BaseException as exc:  # main lets anything but DemoRLError (and a full disk) through: a bug
            return {"outcome": "unclean", "detail": f"{type(exc).__name__}: {exc}"[:2000], "trace": _trace()}
    text = err.getvalue()
    errors = [line for line in text.splitlines() if line.startswith("error:")]
    if code == 0:
        return {"outcome": "ok", "detail": out.getvalue().strip()[-300:]}
    if code == 1 and len(errors) == 1 and "Traceback" not in text:
        return {"outcome": "error", "detail": errors[0][:300]}
    return {"outcome": "unclean", "detail": f"exit {code}: {text[-2000:]}"}


def _trace() -> str:
    return traceback.format_exc()[-3000:]


def _api(fn: Any) -> dict[str, Any]:
    from demo_rl.errors import DemoRLError

    try:
        detail = fn()
    except DemoRLError as exc:
        text = str(exc)
        if "\n" in text.strip() or not text.strip():
            return {"outcome": "unclean", "detail": f"multi-line or empty {type(exc).__name__}: {text[:500]!r}"}
        return {"outcome": "error", "detail": f"{type(exc).__name__}: {text[:300]}"}
    except BaseException as exc:
        return {"outcome": "unclean", "detail": f"{type(exc).__name__}: {exc}"[:2000], "trace": _trace()}
    return {"outcome": "ok", "detail": str(detail)[:300]}


def _gym_make(path: str, vehicle: str) -> str:
    import gymnasium as gym
    import numpy as np

    from demo_rl.envs.registration import ENV_IDS, register_envs

    register_envs()
    env = gym.make(ENV_IDS[vehicle], map=path)
    try:
        obs, _ = env.reset(seed=0)
        for _ in range(3):
            obs, *_ = env.step(np.array([1.0, 0.3], dtype=np.float32))
        if not np.all(np.isfinite(obs)):
            raise AssertionError(f"non-finite observation {obs}")
    finally:
        env.close()
    return "stepped"


def _pretrain(path: str) -> dict[str, Any]:
    from demo_rl.pretrain.dataset import load_demo_arrays

    loaded = _api(lambda: len(load_demo_arrays([path], "car")[0]))
    if loaded["outcome"] != "ok":
        return loaded
    with tempfile.TemporaryDirectory() as d:
        cfg = Path(d) / "bc.yaml"
        cfg.write_text(PRETRAIN_CONFIG)
        args = ["pretrain", "--method", "bc", "--demos", path, "--out", str(Path(d) / "run"), "--config", str(cfg)]
        return _cli([*args, "--no-progress"])


def _reset_peak_rss() -> bool:
    """Restart the kernel's count of this process's peak resident memory (Linux: ``VmHWM``), so the peak read after
    a case is that case's, not the worker's lifetime peak (an earlier BC training case in the same worker)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return True


def _peak_rss_mb(reset: bool) -> float:
    """Peak resident memory in MB since :func:`_reset_peak_rss` (or of the worker's life, where it cannot reset)."""
    import resource

    if reset:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _model_load(path: str) -> dict[str, Any]:
    import time

    from demo_rl.policies.ensemble import load_model

    reset = _reset_peak_rss()
    start = time.perf_counter()
    answer = _api(lambda: type(load_model(path)).__name__)
    answer["seconds"] = time.perf_counter() - start
    answer["peak_mb"] = _peak_rss_mb(reset)
    return answer


def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """Run one case (see the module docstring)."""
    kind, path = case["kind"], case["path"]
    if kind == "model_load":
        return _model_load(path)
    if kind == "maps_check":
        return _cli(["maps", "check", path])
    if kind == "gym_make":
        return _api(lambda: _gym_make(path, case.get("vehicle", "car")))
    if kind == "demos_validate":
        return _cli(["demos", "validate", path])
    if kind == "pretrain":
        return _pretrain(path)
    raise ValueError(f"unknown case kind {kind!r}")


def main() -> None:
    """Answer cases until stdin closes."""
    import warnings

    warnings.simplefilter("ignore")
    out = sys.stdout
    sys.stdout = sys.stderr  # only answers go to the real stdout
    out.write(json.dumps({"ready": True}) + "\n")
    out.flush()
    for line in sys.stdin:
        result = run_case(json.loads(line))
        out.write(json.dumps(result) + "\n")
        out.flush()


class Worker:
    """The parent's handle on a worker process: :meth:`run` sends a case and waits ``timeout`` seconds for the
    answer; a worker that died (crash) or did not answer (hang) is reported as such and replaced."""

    def __init__(self, cwd: Path, env: dict[str, str], timeout: float = 60.0) -> None:
        self.cwd, self.env, self.timeout = cwd, env, timeout
        self.proc: subprocess.Popen[str] | None = None
        self.cases = 0

    def _start(self) -> subprocess.Popen[str]:
        proc = subprocess.Popen(
            [sys.executable, "-m", "tests.reliability.fuzz_worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            cwd=self.cwd,
            env=self.env,
        )
        ready = self._read(proc, 120.0)
        if ready is None or not ready.get("ready"):
            proc.kill()
            raise RuntimeError("the fuzz worker did not start")
        return proc

    @staticmethod
    def _read(proc: subprocess.Popen[str], timeout: float) -> dict[str, Any] | None:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], timeout)
        if not ready:
            return None
        line = proc.stdout.readline()
        return json.loads(line) if line else None

    def run(self, case: dict[str, Any], timeout: float | None = None) -> dict[str, Any]:
        """The worker's answer to ``case``, or ``{"outcome": "crash" | "hang", ...}``."""
        if self.proc is None or self.proc.poll() is not None:
            self.proc = self._start()
        assert self.proc.stdin is not None
        self.cases += 1
        self.proc.stdin.write(json.dumps(case) + "\n")
        self.proc.stdin.flush()
        answer = self._read(self.proc, timeout or self.timeout)
        if answer is not None:
            return answer
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None
            return {"outcome": "hang", "detail": f"no answer in {timeout or self.timeout:g} s"}
        code = self.proc.wait()
        self.proc = None
        return {"outcome": "crash", "detail": f"the worker died with exit code {code}"}

    def close(self) -> None:
        """Stop the worker."""
        if self.proc is not None and self.proc.poll() is None:
            assert self.proc.stdin is not None
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    main()
