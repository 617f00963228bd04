"""``demo-rl finetune``: --resume keeps the run's own steps, Ctrl-C checkpoints and says how to continue, the
--n-envs bound."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from demo_rl.cli.app import main

ROOT = Path(__file__).resolve().parents[2]
TINY = "ppo: {n_envs: 2, n_steps: 32, batch_size: 32, n_epochs: 1, net_arch: [16, 16]}\ncheckpoint_every: 64\n"


def _config(tmp_path: Path, text: str = TINY) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(text)
    return path


def _run(*args: str) -> list[str]:
    return ["finetune", "--difficulty", "0", "--no-progress", *args]


def test_resume_trains_to_the_runs_own_steps(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run, cfg = tmp_path / "run", _config(tmp_path)
    assert main(_run("--out", str(run), "--config", str(cfg), "--steps", "128")) == 0
    capsys.readouterr()
    model = run / "model.zip"
    stamp = model.stat().st_mtime_ns
    # A finished run says so and leaves its model alone.
    assert main(["finetune", "--out", str(run), "--resume", "--no-progress"]) == 0
    out = capsys.readouterr().out.strip()
    assert out == f"{run} is finished: 128 of its 128 steps are done and model.zip is unchanged " + (
        "(--resume --steps N with N > 128 extends it)"
    )
    assert model.stat().st_mtime_ns == stamp
    # Fewer steps than done: one line, exit 1.
    assert main(["finetune", "--out", str(run), "--resume", "--steps", "64"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --steps 64 is less than the 128 steps") and len(err.splitlines()) == 1
    assert model.stat().st_mtime_ns == stamp
    # More: it extends, says so, and the run's total is the new one.
    assert main(["finetune", "--out", str(run), "--resume", "--steps", "192", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"extending {run} from 128 to 192 steps (--steps), from step 128" in out
    assert json.loads((run / "config.json").read_text())["finetune"]["steps"] == 192
    assert (run / "checkpoints" / "step_192.json").exists()
    assert main(["finetune", "--out", str(run), "--resume", "--no-progress"]) == 0
    assert "is finished: 192 of its 192 steps" in capsys.readouterr().out


def test_n_envs_has_a_bound(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(_run("--out", str(tmp_path / "a"), "--n-envs", "100000")) == 1
    err = capsys.readouterr().err.strip()
    assert err == "error: --n-envs must be at most 256 (the envs step in one process), got 100000"
    cfg = _config(tmp_path, "ppo: {n_envs: 100000}\n")
    assert main(_run("--out", str(tmp_path / "b"), "--config", str(cfg))) == 1
    err = capsys.readouterr().err.strip()
    assert (
        len(err.splitlines()) == 1
        and "ppo.n_envs must be at most 256 (the envs step in one process), got 100000" in err
    )
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_ctrl_c_writes_a_checkpoint_says_how_to_continue_and_resume_goes_on_from_it(tmp_path: Path) -> None:
    """A real ``finetune`` process, SIGINT once it has trained: within 2 s a checkpoint of the step reached, one line
    saying how to continue, exit 130; ``--resume`` continues from that step. Long updates (many epochs) make the
    key likely to land in one, which is abandoned (the checkpoint's counters show whole updates only)."""
    run = tmp_path / "run"
    epochs = 40
    cfg = _config(tmp_path, TINY.replace("n_epochs: 1", f"n_epochs: {epochs}").replace("64", "1000000"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "demo_rl", *_run("--out", str(run), "--config", str(cfg), "--steps", "1000000")]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while not (run / "progress.csv").exists() or len((run / "progress.csv").read_text().splitlines()) < 3:
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        t_key = time.time()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, (out, err)
    (state_path,) = (run / "checkpoints").glob("step_*.json")
    assert state_path.stat().st_mtime - t_key < 2.0
    state = json.loads(state_path.read_text())
    step = state["steps"]
    assert step > 0 and not (run / "model.zip").exists()
    assert out.strip().splitlines()[-1] == f"stopped at step {step}; `demo-rl finetune --out {run} --resume` continues"
    assert err.strip() == ""
    assert state["model"]["n_updates"] == epochs * state["model"]["rollouts_trained"]  # no half-done update
    resumed = subprocess.run(
        [sys.executable, "-m", "demo_rl", "finetune", "--out", str(run), "--resume", "--steps", str(step + 64)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"resuming {run} from step {step} to {step + 64} steps" in resumed.stdout
    assert (run / "model.zip").exists() and (run / "checkpoints" / f"step_{step + 64}.json").exists()
