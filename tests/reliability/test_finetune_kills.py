"""``demo-rl finetune`` killed with SIGKILL at random points, each time continued with ``--resume``.

The run must complete; its logs must have one row per rollout (and per evaluation) without gaps or duplicates,
equal to an uninterrupted run's except for the wall-clock columns; every checkpoint and the final weights must
equal the uninterrupted run's (same seed); and no committed checkpoint (a zip with its .json) may change or
disappear after a kill: 0 bytes lost.

Kill points are drawn from a seeded ``random.Random``: some at a random time after the launch (imports, the
first evaluation, before the first checkpoint), most when the log has reached a random step, plus a random
few milliseconds, so that kills land in a rollout, in the update, and between or inside the writes of a
checkpoint's zip and .json. A relaunch uses ``--resume`` once the run folder has its ``config.json`` (a run
stopped before its first checkpoint then starts again from step 0), and a plain start otherwise.
"""

from __future__ import annotations

import json
import random
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import torch as th

from demo_rl.policies.loader import load_policy
from tests.reliability.helpers import (
    committed_checkpoints,
    csv_rows,
    log_steps,
    record_figures,
    run_cli,
    sha256,
    start_cli,
)

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")

STEPS = 1280
ROLLOUT = 64  # n_envs × n_steps
EVAL_EVERY = 192
CONFIG = f"""
steps: {STEPS}
seed: 5
checkpoint_every: {ROLLOUT}
eval_every: {EVAL_EVERY}
eval_episodes: 1
eval_time_limit_s: 5.0
eval_difficulty: 0.1
stall_timeout_s: 1.0
ppo: {{n_envs: 2, n_steps: 32, batch_size: 32, n_epochs: 2, net_arch: [16, 16], torch_threads: 1}}
"""
# Promotion after three episodes and rehearsal draws: the curriculum state and the lesson RNGs matter.
CURRICULUM = """
rehearsal: 0.3
lessons:
  - {name: a, difficulty: 0.0, completion: {measure: reward, threshold: -100, min_lesson_length: 3}}
  - {name: b, difficulty: 0.2}
"""
WALL_CLOCK_COLUMNS = ("fps", "wall_s")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("ft-inputs")
    (d / "tiny.yaml").write_text(CONFIG)
    (d / "cur.yaml").write_text(CURRICULUM)
    return d / "tiny.yaml", d / "cur.yaml"


def finetune_args(out: Path, inputs: tuple[Path, Path], *, resume: bool) -> list[str]:
    """The command line of a launch (``--init init.zip`` when the config's folder has one: a resumed run reads
    its init from its config.json)."""
    config, curriculum = inputs
    args = ["finetune", "--out", str(out), "--config", str(config), "--curriculum", str(curriculum), "--no-progress"]
    if resume:
        return [*args, "--resume"]
    init = config.parent / "init.zip"
    return [*args, "--init", str(init)] if init.exists() else args


@pytest.fixture(scope="module")
def reference(inputs: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted run."""
    out = tmp_path_factory.mktemp("ft-reference") / "run"
    r = run_cli(*finetune_args(out, inputs, resume=False))
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _last_logged_step(run_dir: Path) -> int:
    """The steps of the last whole row of progress.jsonl (-1 if none)."""
    try:
        text = (run_dir / "progress.jsonl").read_text()
    except OSError:
        return -1
    for line in reversed(text.splitlines(keepends=True)):
        if line.endswith("\n"):
            try:
                return int(json.loads(line)["steps"])
            except (ValueError, KeyError):
                return -1
    return -1


@dataclass
class KillReport:
    """What a sequence of kills did."""

    kills: int = 0
    launches: int = 0
    before_first_checkpoint: int = 0
    partial_checkpoint: int = 0
    """Kills that left a checkpoint zip without its .json, or a temporary file of an interrupted write."""
    committed: dict[int, tuple[str, int]] = field(default_factory=dict)
    """Committed checkpoints seen after a kill: step → (sha256, size)."""
    bytes_lost: int = 0
    kill_steps: list[int] = field(default_factory=list)
    """The last logged step at each kill (-1: nothing logged yet)."""


def _inspect_after_kill(run_dir: Path, report: KillReport) -> None:
    """Every checkpoint committed so far is still there, unchanged, and the latest loads."""
    now = committed_checkpoints(run_dir)
    for step, (digest, size) in report.committed.items():
        if step not in now or _pair_digest(now[step]) != digest:
            report.bytes_lost += size
    for step, zip_path in now.items():
        report.committed.setdefault(step, (_pair_digest(zip_path), _pair_size(zip_path)))
    if not now:
        report.before_first_checkpoint += 1
    else:
        latest = now[max(now)]
        load_policy(latest)  # a ModelError here fails the test: the checkpoint a resume uses is damaged
        json.loads(latest.with_suffix(".json").read_text())
    ck = run_dir / "checkpoints"
    if ck.is_dir():
        orphans = [z for z in ck.glob("step_*.zip") if not z.with_suffix(".json").exists()]
        temporaries = list(ck.glob(".*.tmp*"))
        if orphans or temporaries:
            report.partial_checkpoint += 1


def _pair_digest(zip_path: Path) -> str:
    return sha256(zip_path) + sha256(zip_path.with_suffix(".json"))


def _pair_size(zip_path: Path) -> int:
    return zip_path.stat().st_size + zip_path.with_suffix(".json").stat().st_size


def kill_and_resume(run_dir: Path, inputs: tuple[Path, Path], kills: int, seed: int) -> KillReport:
    """Launch the run, SIGKILL it ``kills`` times at random points (seeded), then let a last ``--resume`` finish."""
    rng = random.Random(seed)
    targets = sorted(rng.uniform(0, STEPS - 6 * ROLLOUT) for _ in range(kills - 1))
    # The first kill comes during the start (imports, first evaluation): before the first checkpoint.
    plan: list[tuple[str, float]] = [("time", rng.uniform(0.3, 4.0))]
    plan += [("time", rng.uniform(0.3, 4.0)) if rng.random() < 0.25 else ("step", t) for t in targets]
    report = KillReport()
    for kind, value in plan:
        before = _last_logged_step(run_dir)
        proc = start_cli(*finetune_args(run_dir, inputs, resume=(run_dir / "config.json").exists()))
        report.launches += 1
        t0 = time.monotonic()
        while proc.poll() is None:
            if kind == "time" and time.monotonic() - t0 >= value:
                break
            if kind == "step":
                last = _last_logged_step(run_dir)
                if last >= value and last > before:
                    time.sleep(rng.uniform(0.0, 0.05))
                    break
            if time.monotonic() - t0 > 240:
                break
            time.sleep(0.005)
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) before kill {report.kills + 1} at {kind} {value:.2f}")
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        report.kills += 1
        report.kill_steps.append(_last_logged_step(run_dir))
        _inspect_after_kill(run_dir, report)
    final = run_cli(*finetune_args(run_dir, inputs, resume=(run_dir / "config.json").exists()))
    report.launches += 1
    assert final.returncode == 0, final.stderr[-3000:]
    return report


def assert_same_run(run_dir: Path, reference: Path) -> int:
    """The logs, every checkpoint's weights and the final weights equal the uninterrupted run's; returns the
    number of checkpoints compared."""
    steps = log_steps(run_dir)
    rollouts = list(range(ROLLOUT, STEPS + 1, ROLLOUT))
    assert steps["progress.csv"] == rollouts, steps["progress.csv"]  # no gap, no duplicate
    assert steps["progress.jsonl"] == rollouts, steps["progress.jsonl"]
    assert steps["eval.csv"] == list(range(0, STEPS, EVAL_EVERY)), steps["eval.csv"]
    assert csv_rows(run_dir / "progress.csv", WALL_CLOCK_COLUMNS) == csv_rows(
        reference / "progress.csv", WALL_CLOCK_COLUMNS
    )
    assert csv_rows(run_dir / "eval.csv") == csv_rows(reference / "eval.csv")
    mine, theirs = committed_checkpoints(run_dir), committed_checkpoints(reference)
    assert set(mine) == set(theirs) == set(rollouts)
    for step in sorted(mine):
        _assert_same_weights(mine[step], theirs[step])
    _assert_same_weights(run_dir / "model.zip", reference / "model.zip")
    history = json.loads((run_dir / "curriculum_history.json").read_text())
    assert history == json.loads((reference / "curriculum_history.json").read_text()) and history
    return len(mine)


def _assert_same_weights(a: Path, b: Path) -> None:
    sa, sb = load_policy(a).policy.state_dict(), load_policy(b).policy.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert th.equal(sa[k], sb[k]), f"{a} vs {b}: {k} differs"


def _run_kills(tmp_path: Path, inputs: tuple[Path, Path], reference: Path, kills: int, seed: int) -> KillReport:
    run_dir = tmp_path / "run"
    t0 = time.monotonic()
    report = kill_and_resume(run_dir, inputs, kills, seed)
    compared = assert_same_run(run_dir, reference)
    assert report.kills == kills and report.bytes_lost == 0
    record_figures(
        f"finetune_kills[seed={seed}]",
        kills_survived=report.kills,
        launches=report.launches,
        kills_before_first_checkpoint=report.before_first_checkpoint,
        kills_leaving_partial_checkpoint=report.partial_checkpoint,
        committed_checkpoints_checked=len(report.committed),
        checkpoints_equal_to_uninterrupted=compared,
        bytes_lost=report.bytes_lost,
        kill_steps=report.kill_steps,
        seconds=round(time.monotonic() - t0, 1),
    )
    return report


def test_finetune_survives_random_kills(tmp_path: Path, inputs: tuple[Path, Path], reference: Path) -> None:
    """Six kills (each relaunch costs the CLI's start-up, about 5 s); the slow variant kills ten times."""
    _run_kills(tmp_path, inputs, reference, kills=6, seed=0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_finetune_survives_ten_random_kills(
    tmp_path: Path, inputs: tuple[Path, Path], reference: Path, seed: int
) -> None:
    _run_kills(tmp_path, inputs, reference, kills=10, seed=seed)


@pytest.fixture(scope="module")
def over_init_inputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A residual over its frozen start policy (``residual.base: init``) of a briefly trained clone."""
    from demo_rl.envs.config import TRAINING_OBSERVATION
    from demo_rl.policies.ppo import PPOConfig
    from demo_rl.policies.testing import tiny_model

    d = tmp_path_factory.mktemp("ft-over-init-inputs")
    ppo = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(16, 16))
    tiny_model(d / "init.zip", ppo=ppo, observation=TRAINING_OBSERVATION, train_steps=64)
    (d / "tiny.yaml").write_text(CONFIG + "residual: {base: init, scale: 0.3}\nwarmup: {rollouts: 2}\n")
    (d / "cur.yaml").write_text(CURRICULUM)
    return d / "tiny.yaml", d / "cur.yaml"


def test_a_residual_over_its_start_policy_survives_random_kills(
    tmp_path: Path, over_init_inputs: tuple[Path, Path]
) -> None:
    """Its checkpoints hold the frozen base with the correction: killed and resumed, it ends bitwise as the
    uninterrupted run."""
    reference = tmp_path / "reference"
    r = run_cli(*finetune_args(reference, over_init_inputs, resume=False))
    assert r.returncode == 0, r.stderr[-3000:]
    assert load_policy(reference / "model.zip").card.residual.base == "init"
    _run_kills(tmp_path, over_init_inputs, reference, kills=3, seed=4)
