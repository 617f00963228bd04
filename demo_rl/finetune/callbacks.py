"""SB3 callbacks of a fine-tuning run: curriculum, progress log, checkpoints, progress bar."""

from __future__ import annotations

import csv
import json
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from demo_rl.finetune.config import FinetuneConfig
from demo_rl.finetune.curriculum import CurriculumTracker
from demo_rl.finetune.diagnostics import DIAG_FIELDS, EVAL_FIELDS

PROGRESS_FIELDS = (
    "steps",
    "episodes",
    "lesson",
    "lesson_name",
    "success_rate",
    "episode_return",
    "episode_time_s",
    "episode_collisions",
    "stall_rate",
    *DIAG_FIELDS,
    "fps",
    "wall_s",
)


class CurriculumCallback(BaseCallback):
    """Feeds finished episodes into the curriculum tracker; logs lesson changes.

    Runs inside the single ``learn()`` call: lessons change by updating the shared tracker, which every env's
    :class:`~demo_rl.finetune.vec.LessonWrapper` reads at its next reset.
    """

    def __init__(self, tracker: CurriculumTracker, window: int = 100, echo: Any = None) -> None:
        super().__init__()
        self.tracker = tracker
        self.successes: deque[float] = deque(maxlen=window)
        self.returns: deque[float] = deque(maxlen=window)
        self.times: deque[float] = deque(maxlen=window)
        self.collisions: deque[float] = deque(maxlen=window)
        self.stalls: deque[float] = deque(maxlen=window)
        self.echo = echo

    def _on_step(self) -> bool:
        dones = self.locals["dones"]
        infos = self.locals["infos"]
        for done, info in zip(dones, infos, strict=True):
            if not done:
                continue
            success = bool(info.get("success", False))
            ret = float(info.get("episode_return", 0.0))
            self.successes.append(float(success))
            self.returns.append(ret)
            self.times.append(float(info.get("time_s", 0.0)))
            self.collisions.append(float(info.get("collisions", 0)))
            self.stalls.append(float(info.get("stalled", False)))
            change = self.tracker.record(
                success=success, episode_return=ret, lesson_index=int(info.get("lesson", 0)), step=self.num_timesteps
            )
            if change is not None:
                h = self.tracker.state.history[-1]
                self.logger.record("curriculum/lesson", self.tracker.state.lesson)
                msg = (
                    f"curriculum: {h['reason']} {h['from']} → {h['to']} at step {h['step']} "
                    f"(smoothed {h['smoothed']:.3f})"
                )
                if self.echo is not None:
                    self.echo(msg)
                if change == "promote":
                    # Fresh statistics for the new lesson.
                    self.successes.clear()
                    self.returns.clear()
                    self.times.clear()
                    self.collisions.clear()
                    self.stalls.clear()
        return True

    def window_state(self) -> dict[str, list[float]]:
        """The recent episodes' outcomes behind :meth:`summary`, for a checkpoint."""
        return {
            "successes": list(self.successes),
            "returns": list(self.returns),
            "times": list(self.times),
            "collisions": list(self.collisions),
            "stalls": list(self.stalls),
        }

    def restore_window(self, state: dict[str, list[float]]) -> None:
        """Restore what :meth:`window_state` saved (a resumed run's progress rows then continue unchanged)."""
        for name, values in state.items():
            if name == "guided":  # a checkpoint from before Jump-Start RL's removal (always 0 then)
                continue
            window: deque[float] = getattr(self, name)
            window.clear()
            window.extend(float(v) for v in values)

    def summary(self) -> dict[str, float]:
        """Mean success, return, time, collisions and stalls over the recent episodes."""

        def mean(d: deque[float]) -> float:
            return float(np.mean(d)) if d else float("nan")

        return {
            "success_rate": mean(self.successes),
            "episode_return": mean(self.returns),
            "episode_time_s": mean(self.times),
            "episode_collisions": mean(self.collisions),
            "stall_rate": mean(self.stalls),
        }


class ProgressCallback(BaseCallback):
    """Appends a row per rollout to progress.csv and progress.jsonl; TensorBoard scalars; a tqdm bar.

    ``diagnostics`` gives the rollout's :data:`~demo_rl.finetune.diagnostics.DIAG_FIELDS` for the row (the
    :class:`~demo_rl.finetune.diagnostics.DiagnosticsCallback` before this one computes them)."""

    def __init__(
        self,
        run_dir: Path,
        curriculum_cb: CurriculumCallback,
        total_steps: int,
        progress_bar: bool = True,
        wall_offset: float = 0.0,
        diagnostics: Callable[[], dict[str, float]] | None = None,
    ) -> None:
        super().__init__()
        self.diagnostics = diagnostics
        self.run_dir = run_dir
        self.cur = curriculum_cb
        self.total = total_steps
        self.bar: Any = None
        self.progress_bar = progress_bar
        self.t0 = time.perf_counter()
        self.wall_offset = wall_offset
        self.last_steps = 0
        self.last_t = self.t0
        self.csv_fields: tuple[str, ...] = PROGRESS_FIELDS

    def _on_training_start(self) -> None:
        self.last_steps = self.num_timesteps
        path = self.run_dir / "progress.csv"
        # A resumed run keeps its file's columns (runs from before a column was added lack it; the JSONL has all).
        self.csv_fields = (_csv_header(path) if path.exists() else ()) or PROGRESS_FIELDS
        if self.progress_bar:
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=self.total, initial=min(self.num_timesteps, self.total), unit="step", dynamic_ncols=True
            )

    def _on_step(self) -> bool:
        if self.bar is not None:  # the last rollout may go past the total: the bar stops at it
            self.bar.update(max(0, min(self.model.n_envs, self.total - self.bar.n)))
        return True

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        s = self.cur.summary()
        tr = self.cur.tracker
        row = {
            "steps": self.num_timesteps,
            "episodes": tr.state.total_episodes,
            "lesson": tr.state.lesson,
            "lesson_name": tr.lesson.name,
            **s,
            **(self.diagnostics() if self.diagnostics is not None else {}),
            "fps": (self.num_timesteps - self.last_steps) / max(1e-9, now - self.last_t),
            "wall_s": self.wall_offset + now - self.t0,
        }
        self.last_steps, self.last_t = self.num_timesteps, now
        path = self.run_dir / "progress.csv"
        write_header = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.csv_fields, extrasaction="ignore")
            if write_header:
                w.writeheader()
            w.writerow({k: (round(v, 6) if isinstance(v, float) else v) for k, v in row.items()})
        with open(self.run_dir / "progress.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        for k in ("success_rate", "episode_return", "episode_time_s", "stall_rate"):
            v = float(row[k])  # type: ignore[arg-type]
            if np.isfinite(v):
                self.logger.record(f"demo_rl/{k}", v)
        self.logger.record("demo_rl/lesson", row["lesson"])
        if self.bar is not None:
            self.bar.set_postfix_str(f"lesson {row['lesson_name']} {success_text(s['success_rate'])}")

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def success_text(rate: float) -> str:
    """The progress bar's success figure: the recent episodes' success rate, or that none has finished yet
    (the rate of no episode is NaN)."""
    return f"success {rate:.2f}" if np.isfinite(rate) else "no episode finished yet"


def _csv_header(path: Path) -> tuple[str, ...]:
    with open(path, newline="") as f:
        return tuple(next(csv.reader(f), ()))


LOG_FILES = ("progress.csv", "progress.jsonl", "eval.csv")
"""The run's logs with a row per rollout or evaluation, each row starting with its ``steps``."""


def truncate_logs(run_dir: Path, step: int) -> dict[str, int]:
    """Cut the run's logs (:data:`LOG_FILES`) back to the rows of steps up to ``step`` (a checkpoint's), before a
    resumed run appends its own: rows written after that checkpoint by the interrupted session would otherwise
    appear twice, and a row the kill cut off would be malformed. Each file is rewritten atomically; returns the
    rows dropped per file."""
    from demo_rl.runinfo import atomic_output

    dropped: dict[str, int] = {}
    for name in LOG_FILES:
        path = run_dir / name
        if not path.exists():
            continue
        data = path.read_bytes()
        lines = data.splitlines(keepends=True)
        keep: list[bytes] = []
        for i, line in enumerate(lines):
            if not line.endswith(b"\n"):  # the last row, cut off by the kill
                continue
            if i == 0 and not name.endswith(".jsonl"):
                keep.append(line)  # the CSV header
                continue
            row_step = _row_step(line, jsonl=name.endswith(".jsonl"))
            if row_step is not None and row_step <= step:
                keep.append(line)
        if len(keep) == len(lines):
            continue
        dropped[name] = len(lines) - len(keep)
        if not keep:  # not even a whole CSV header: the resumed run writes the file anew
            path.unlink()
            continue
        with atomic_output(path) as tmp:
            tmp.write_bytes(b"".join(keep))
    return dropped


def _row_step(line: bytes, *, jsonl: bool) -> int | None:
    """The ``steps`` of a log row, or None for a row that cannot be read."""
    try:
        return int(json.loads(line)["steps"] if jsonl else line.split(b",", 1)[0])
    except (ValueError, KeyError, TypeError):
        return None


class CheckpointCallback(BaseCallback):
    """Saves the model and the run state every ``every`` steps, at the start of the rollout after the one that
    reached them: SB3 calls ``on_rollout_end`` before it trains on the rollout, so a checkpoint taken there would
    hold the weights from before that update and a resumed run would never make it. At the next rollout's start
    the update is done, and the state (weights, optimiser, RNGs, episodes in progress) is exactly what the rest of
    the run continues from. The run's last checkpoint is written by :func:`~demo_rl.finetune.train.finetune`."""

    def __init__(self, every: int, save: Any) -> None:
        super().__init__()
        self.every = every
        self.save = save
        self.next_at = 0

    def _on_training_start(self) -> None:
        self.next_at = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self.next_at:
            self.save()
            self.next_at = (self.num_timesteps // self.every + 1) * self.every


class StopCallback(BaseCallback):
    """Ends ``learn()`` early, leaving a state a checkpoint can hold: on Ctrl-C (:meth:`interrupt`) and once the
    run's total training time (``offset_s`` from earlier sessions plus this one) reaches ``limit_s``.

    It must come first in the run's callbacks. While the envs step, a stop request ends the rollout at the next
    env step (SB3 then skips the update of the partial rollout; :meth:`settle` completes that last step's
    bookkeeping). During an update (from the rollout's end to the next one's start) Ctrl-C raises
    KeyboardInterrupt at once, and :meth:`undo_update` puts back the weights, optimiser and counters this callback
    copied at the rollout's end, so that the state is again that of the rollout's end. Either way the interrupt
    takes effect within an env step or at once, not after an update of many seconds."""

    def __init__(self, limit_s: float | None = None, offset_s: float = 0.0) -> None:
        super().__init__()
        self.limit_s = limit_s
        self.offset_s = offset_s
        self.t0 = time.perf_counter()
        self.interrupted = False
        self.reason: str | None = None
        self.updating = False
        self._halted: dict[str, Any] | None = None
        self._snapshot: dict[str, Any] | None = None

    def interrupt(self) -> None:
        """Ctrl-C (the SIGINT handler): stop at the next env step, or now if an update is under way."""
        self.interrupted = True
        if self.updating:
            self.updating = False
            raise KeyboardInterrupt

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self.updating = False

    def _on_step(self) -> bool:
        if self.interrupted:
            self.reason = "interrupt"
        elif self.limit_s is not None and self.offset_s + time.perf_counter() - self.t0 >= self.limit_s:
            self.reason = "time"
        if self.reason is None:
            return True
        self._halted = {k: self.locals[k] for k in ("new_obs", "dones", "infos")}
        return False

    def _on_rollout_end(self) -> None:
        import copy

        model: Any = self.model
        optim = model.policy.optimizer.state_dict()  # (its tensors are the live ones, which the update changes)
        self._snapshot = {
            "policy": {k: v.clone() for k, v in model.policy.state_dict().items()},
            "optimizer": {
                "state": {i: {k: _copied(v) for k, v in s.items()} for i, s in optim["state"].items()},
                "param_groups": copy.deepcopy(optim["param_groups"]),
            },
            "n_updates": model._n_updates,
            "rollouts_trained": model._rollouts_trained,
        }
        self.updating = True

    def undo_update(self, model: Any) -> None:
        """Put back what :meth:`_on_rollout_end` copied (an update that Ctrl-C cut short)."""
        self.updating = False
        snap = self._snapshot
        if snap is None:
            return
        model.policy.load_state_dict(snap["policy"])
        model.policy.optimizer.load_state_dict(snap["optimizer"])
        model._n_updates = snap["n_updates"]
        model._rollouts_trained = snap["rollouts_trained"]

    def settle(self, model: Any) -> None:
        """After ``learn()``: no more interrupts at once; if a stop ended a rollout, do for its last env step what
        SB3's ``collect_rollouts`` skips when a callback stops it (the episode-info buffers, the last observation
        and episode starts), so that a checkpoint holds the state after that step."""
        self.updating = False
        if self._halted is not None:
            h, self._halted = self._halted, None
            model._update_info_buffer(h["infos"], h["dones"])
            model._last_obs = h["new_obs"]
            model._last_episode_starts = h["dones"]


def _copied(value: Any) -> Any:
    """A tensor's copy (``clone``; ``copy.deepcopy`` of an optimiser's state is ~100× slower), other values as
    they are."""
    return value.clone() if hasattr(value, "clone") else value


class EvalCallback(BaseCallback):
    """Every ``every`` steps, the deterministic and the sampled policy on fixed held-out random maps → ``eval.csv``
    (:func:`~demo_rl.finetune.diagnostics.evaluate_held_out`)."""

    def __init__(self, run_dir: Path, cfg: FinetuneConfig) -> None:
        super().__init__()
        self.path = run_dir / "eval.csv"
        self.cfg = cfg
        self.every = cfg.eval_every
        self.next_at = 0

    def _on_training_start(self) -> None:
        self.next_at = (self.num_timesteps // self.every + 1) * self.every
        if self.num_timesteps == 0:
            self.evaluate()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.num_timesteps >= self.next_at:
            self.evaluate()
            self.next_at = (self.num_timesteps // self.every + 1) * self.every

    def evaluate(self) -> dict[str, float]:
        """Run the evaluation now and append a row."""
        from demo_rl.finetune.diagnostics import evaluate_held_out

        row = {"steps": self.num_timesteps, **evaluate_held_out(self.model, self.cfg)}
        new = not self.path.exists() or self.path.stat().st_size == 0
        # A resumed run keeps its file's columns (runs from before the sampled columns lack them).
        fields = EVAL_FIELDS if new else (_csv_header(self.path) or EVAL_FIELDS)
        with open(self.path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(fields), extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)
        for key in ("success_rate", "mean_time_s", "sampled_success_rate", "sampled_mean_time_s", "success_gap"):
            self.logger.record(f"eval/{key}", row[key])
        return row
