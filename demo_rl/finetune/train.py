"""``finetune()``: PPO under a curriculum, from scratch or from a pretrained policy, resumable and interruptible.

A run is built in three places, each once: :func:`build_envs` (the vectorised training envs, with what the run's
extras add: lessons, the residual base, Jump-Start RL, GAIL's reward), :func:`build_model` (a fresh PPO, from the
``--init`` policy's card and weights; a resumed run's is this one with its checkpoint's state loaded,
:func:`resume_model`) and :func:`build_callbacks`. The optional parts a config switches on are
:mod:`demo_rl.finetune.extras`, composed here without a branch on any of them.

Run folder::

    RUN_DIR/config.json        resolved FinetuneConfig + curriculum + init, written at start (steps: the run's total)
    RUN_DIR/meta.json          versions, git SHA, command, seeds, init policy hash
    RUN_DIR/progress.csv|jsonl one row per rollout: steps, lesson, success rate, return, time per episode, diag/, fps
    RUN_DIR/eval.csv           the held-out evaluations (``eval_every``): deterministic and sampled policy
    RUN_DIR/diagnostics.json   why PPO does (not) improve: critic, action std, KL to the start, det/sampled gap
    RUN_DIR/tb/                TensorBoard logs
    RUN_DIR/checkpoints/       step_<N>.zip (card, weights, optimiser) and step_<N>.json (the rest; no pickle:
                               :mod:`demo_rl.finetune.checkpoint`)
    RUN_DIR/model.zip          the final model: a model zip with its card (no optimiser state)
    RUN_DIR/curve.png          the training curve
"""

from __future__ import annotations

import contextlib
import json
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.config import to_dict
from demo_rl.errors import ConfigError, ModelError
from demo_rl.finetune.checkpoint import (
    FORMAT,
    Checkpoint,
    latest_checkpoint,
    model_counters,
    read_state,
    read_tensors,
    restore_counters,
    restore_rng,
    rng_state,
    write_zip,
)
from demo_rl.finetune.config import FADE_MIGRATION, FinetuneConfig
from demo_rl.finetune.curriculum import Curriculum, CurriculumState, CurriculumTracker
from demo_rl.finetune.extras import Extra, RunInputs, extras_for
from demo_rl.finetune.init import load_weights, read_init, start_from_init
from demo_rl.policies.card import ModelCard, card_text
from demo_rl.policies.loader import policy_file, save_model
from demo_rl.policies.ppo import FrozenBase, make_ppo, set_action_std
from demo_rl.runinfo import (
    file_sha256,
    git_sha,
    is_disk_full,
    output_error,
    remove_temporaries,
    run_metadata,
    write_json,
)

CONFIG_FORMAT = 2
"""``format`` of a run's ``config.json`` (absent: from before one meaning of ``fade_steps``,
:data:`~demo_rl.finetune.config.FADE_MIGRATION`)."""


@dataclass
class TrainingEnvs:
    """The vectorised training envs of a run.

    Attributes:
        venv: the lesson-wrapped envs in one process.
        wrappers: ``venv``'s envs (the lesson wrappers), whose RNG states checkpoints keep.
        train_env: what PPO steps: ``venv``, or a wrapper of it an extra set (GAIL's reward).
        gail: the GAIL-reward wrapper, if the run keeps GAIL's reward.
    """

    venv: Any
    wrappers: list[Any]
    train_env: Any
    gail: Any = None


def build_envs(cfg: FinetuneConfig, tracker: CurriculumTracker, extras: list[Extra]) -> TrainingEnvs:
    """The training envs: ``cfg.ppo.n_envs`` envs of the lesson the tracker gives, with what ``extras`` add."""
    from demo_rl.finetune.vec import LeanDummyVecEnv, make_env_fns

    kwargs: dict[str, Any] = {}
    for e in extras:
        kwargs.update(e.env_kwargs())
    fns = make_env_fns(cfg.vehicle, cfg.ppo.n_envs, tracker, cfg.seed, cfg.train_env_options(), **kwargs)
    venv = LeanDummyVecEnv(fns)
    envs = TrainingEnvs(venv=venv, wrappers=list(venv.envs), train_env=venv)
    for e in extras:
        e.wrap(envs)
    return envs


def model_card(cfg: FinetuneConfig, model: Any, init_path: Path | None) -> ModelCard:
    """The card of a model this run trains."""
    recipe = {
        "stage": "finetune",
        "config": to_dict(cfg),
        "init": None if init_path is None else str(init_path),
        "steps": int(model.num_timesteps),
        "git_sha": git_sha(),
    }
    return ModelCard.for_model(model, cfg.vehicle, cfg.observation, cfg.ppo, cfg.residual, recipe=recipe)


def build_model(
    cfg: FinetuneConfig,
    venv: Any,
    run_dir: Path,
    init_path: Path | None,
    demos: tuple[np.ndarray, np.ndarray] | None = None,
    extras: list[Extra] | None = None,
) -> Any:
    """A fresh :class:`DemoPPO` with what ``extras`` add (None: those ``cfg`` switches on, with ``demos``),
    optionally initialised from a pretrained policy."""
    from demo_rl.finetune.ppo import DemoPPO

    if extras is None:
        cfg = replace(cfg, warmup=cfg.warmup.resolved(init_path is not None))
        extras = extras_for(cfg, RunInputs(init_path, demos, 0, lambda line: None))
    kwargs: dict[str, Any] = {}
    for e in extras:
        kwargs.update(e.model_kwargs())
    src = None if init_path is None else read_init(init_path, cfg)
    base = None if src is None or cfg.residual.base != "init" else FrozenBase(src.card.policy, cfg.residual.scale)
    model = make_ppo(cfg.ppo, venv, cfg.seed, algo=DemoPPO, tensorboard_log=str(run_dir / "tb"), base=base, **kwargs)
    if src is not None:
        start_from_init(model, src)
        if cfg.init_std is not None:
            set_action_std(model.policy, cfg.init_std)
    for e in extras:
        e.attach(model)
    # The KL term's reference, and diag/kl_to_start's start policy.
    if init_path is not None or any(e.needs_reference() for e in extras):
        model.snapshot_reference_policy()
    return model


@dataclass(frozen=True)
class ResumePlan:
    """What ``--resume`` of a run folder will do.

    Attributes:
        done: env steps its last checkpoint holds (0 without one).
        saved: the run's own total (``config.json``'s ``steps``).
        target: the total this session trains to.
        finished: the run has its model and reached ``target``: nothing to do.
        checkpoint: its last checkpoint (None: it stopped before the first).
    """

    done: int
    saved: int
    target: int
    finished: bool
    checkpoint: Checkpoint | None

    def line(self, run_dir: Path) -> str:
        """The one line that says what the session does."""
        if self.finished:
            return (
                f"{run_dir} is finished: {self.done} of its {self.target} steps are done and model.zip is unchanged "
                f"(--resume --steps N with N > {self.done} extends it)"
            )
        if self.target > self.saved:
            return f"extending {run_dir} from {self.saved} to {self.target} steps (--steps), from step {self.done}"
        if self.target < self.saved:
            return f"resuming {run_dir} from step {self.done} to {self.target} steps (--steps; its own: {self.saved})"
        return f"resuming {run_dir} from step {self.done} to its {self.target} steps"


def plan_resume(run_dir: Path, steps: int | None) -> ResumePlan:
    """What ``--resume`` (with ``--steps`` = ``steps``, None: the run's own) will do in ``run_dir``.

    Raises:
        ConfigError: nothing to resume, or ``steps`` below the steps already done.
        ModelError: a checkpoint of an older demo-rl (an SB3 pickle) or one that cannot be read.
    """
    latest = latest_checkpoint(run_dir)
    path = run_dir / "config.json"
    if not path.exists():
        raise ConfigError(f"{run_dir}: nothing to resume (no config.json and no checkpoints/step_*.zip with its .json)")
    try:
        saved = int(json.loads(path.read_text())["finetune"]["steps"])
    except (OSError, ValueError, KeyError, TypeError, RecursionError) as exc:
        raise ConfigError(f"{path}: not a fine-tuning run's config ({type(exc).__name__})") from None
    done = 0 if latest is None else latest.step
    if steps is not None and steps < done and steps < saved:
        raise ConfigError(
            f"--steps {steps} is less than the {done} steps {run_dir} has done; omit --steps to train to its "
            f"{saved}, or give more than {done}"
        )
    target = saved if steps is None else steps
    finished = latest is not None and done >= target and (run_dir / "model.zip").exists()
    return ResumePlan(done=done, saved=saved, target=target, finished=finished, checkpoint=latest)


def _resumed_config(
    run_dir: Path, cfg: FinetuneConfig, curriculum: Curriculum, init: str | Path | None
) -> tuple[FinetuneConfig, Curriculum, str | Path | None]:
    """A resumed run keeps the settings it started with (``config.json``; ``cfg`` is not used)."""
    from demo_rl.config import from_dict

    path = run_dir / "config.json"
    saved = json.loads(path.read_text())
    raw = dict(saved["finetune"])
    reg = raw.get("regulariser") or {}
    if "format" not in saved and reg.get("kind", "none") != "none" and reg.get("fade_steps") == 0:
        raise ConfigError(f"{path}: {FADE_MIGRATION}")
    if "env" not in raw:  # runs from before the training devices trained on the paper's reward and task
        for key in FinetuneConfig.MOVED_KEYS:
            raw.setdefault(key, 0.0)
    started = from_dict(FinetuneConfig, raw, where=str(path))
    cur = from_dict(Curriculum, saved["curriculum"], where=f"{path} (curriculum)")
    return started, cur, init if init is not None else saved.get("init")


def _clear_run(run_dir: Path) -> None:
    """Remove what a run stopped before its first checkpoint wrote (logs, TensorBoard files, partial checkpoints),
    so that it starts again in the same folder."""
    import shutil

    from demo_rl.finetune.callbacks import LOG_FILES

    for name in (*LOG_FILES, "curve.png", "curriculum_history.json", "diagnostics.json"):
        (run_dir / name).unlink(missing_ok=True)
    for sub in ("tb", "checkpoints"):
        shutil.rmtree(run_dir / sub, ignore_errors=True)
    remove_temporaries(run_dir)


@dataclass
class Session:
    """One ``finetune()`` call's run: its settings, envs, model and what it needs to checkpoint."""

    cfg: FinetuneConfig
    run_dir: Path
    init_path: Path | None
    tracker: CurriculumTracker
    envs: TrainingEnvs
    extras: list[Extra]
    model: Any = None
    wall_offset: float = 0.0
    saved: int | None = None
    """The step of the last checkpoint on disk (None: none yet)."""
    cur_cb: Any = None
    t_start: float = field(default_factory=time.perf_counter)

    def kept(self) -> str:
        """What a failed write leaves."""
        if self.saved is None:
            return "no checkpoint was written yet: free some space and start again (finetune --resume)"
        return f"the checkpoint of step {self.saved} is kept: free some space and continue with finetune --resume"

    def save_checkpoint(self) -> None:
        """Write ``checkpoints/step_<N>.zip`` and then ``step_<N>.json`` (:mod:`demo_rl.finetune.checkpoint`); each
        is written atomically, so a kill leaves the previous checkpoint the latest."""
        model, envs = self.model, self.envs
        n = model.num_timesteps
        state: dict[str, Any] = {
            "format": FORMAT,
            "steps": n,
            "config": to_dict(self.cfg),
            "model": model_counters(model),
            "curriculum": self.tracker.state.to_dict(),
            "rng": {**rng_state(envs.wrappers), "reg_gen": model._reg_gen.get_state().tolist()},
            "wall_s": self.wall_offset + time.perf_counter() - self.t_start,
            "episodes": [w.episode_record() for w in envs.wrappers],
            "episode_starts": np.asarray(model._last_episode_starts, dtype=bool).tolist(),
            "window": self.cur_cb.window_state(),
            "extras": {e.name: e.state() for e in self.extras},
        }
        ck = self.run_dir / "checkpoints"
        path = ck / f"step_{n}.zip"
        try:
            write_zip(path, model, card_text(model_card(self.cfg, model, self.init_path)))
            path = ck / f"step_{n}.json"
            write_json(path, state)
        except OSError as exc:
            raise output_error(path, exc, self.kept()) from None
        self.saved = n


def resume_model(s: Session, ck: Checkpoint) -> None:
    """Set ``s.model`` (built fresh, with its reference policy) to the checkpoint's state: weights, optimiser,
    counters, curriculum, the episodes in progress (replayed), RNG states and the extras' state, so that the run
    continues exactly where the checkpoint was taken."""
    import torch as th

    state = read_state(ck)
    policy, optim = read_tensors(ck)
    model, envs = s.model, s.envs
    try:
        load_weights(model, policy, str(ck.zip))
        model.policy.optimizer.load_state_dict(optim)
        restore_counters(model, state["model"])
        s.tracker.state = CurriculumState.from_dict(state["curriculum"])
        for i, (w, rec) in enumerate(zip(envs.wrappers, state["episodes"], strict=True)):
            envs.venv._save_obs(i, w.replay(rec))
        restore_rng(state["rng"], envs.wrappers)  # after the replay, which consumed the RNGs
        model._reg_gen.set_state(th.tensor(state["rng"]["reg_gen"], dtype=th.uint8))
        envs.venv._reset_seeds()
        model._last_obs = envs.venv._obs_from_buf().copy()
        model._last_episode_starts = np.asarray(state["episode_starts"], dtype=bool)
        if envs.gail is not None:
            envs.gail._old_obs = model._last_obs
        for e in s.extras:
            e.restore(state["extras"].get(e.name, {}))
        s.wall_offset = float(state["wall_s"])
    except (KeyError, TypeError, ValueError, IndexError, RuntimeError) as exc:
        raise ModelError(f"{ck.json}: a damaged checkpoint ({type(exc).__name__}: {str(exc)[:120]})") from None
    s.saved = ck.step


def build_callbacks(s: Session, stop: Any, *, progress_bar: bool, echo: Callable[[str], None]) -> Any:
    """The run's SB3 callbacks: ``stop`` first (it snapshots the weights before each update), curriculum,
    diagnostics, progress, checkpoints, evaluation, then the extras'."""
    from stable_baselines3.common.callbacks import CallbackList

    from demo_rl.finetune.callbacks import CheckpointCallback, CurriculumCallback, EvalCallback, ProgressCallback
    from demo_rl.finetune.diagnostics import DiagnosticsCallback

    cfg = s.cfg
    s.cur_cb = CurriculumCallback(s.tracker, echo=echo)
    diag_cb = DiagnosticsCallback(echo=echo)
    progress = ProgressCallback(
        s.run_dir, s.cur_cb, cfg.steps, progress_bar=progress_bar, wall_offset=s.wall_offset, diagnostics=diag_cb.row
    )
    cbs: list[Any] = [stop, s.cur_cb, diag_cb, progress, CheckpointCallback(cfg.checkpoint_every, s.save_checkpoint)]
    if cfg.eval_every > 0:
        cbs.append(EvalCallback(s.run_dir, cfg))
    for e in s.extras:
        cbs.extend(e.callbacks())
    return CallbackList(cbs)


@contextlib.contextmanager
def _sigint_stops(stop: Any) -> Iterator[None]:
    """Within the block Ctrl-C asks ``stop`` to end training at the next env step (an update under way is
    abandoned at once: :meth:`~demo_rl.finetune.callbacks.StopCallback.interrupt`). Only in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: stop.interrupt())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _start(
    run_dir: Path, cfg: FinetuneConfig, curriculum: Curriculum, init: Any, resume: bool, steps: int | None, echo: Any
) -> tuple[FinetuneConfig, Curriculum, Any, ResumePlan | None]:
    """The settings of this session and, for ``resume``, its plan (its line said; ``config.json`` updated to a new
    ``--steps``); clears a run stopped before its first checkpoint or cuts a resumed one's logs back."""
    from demo_rl.finetune.callbacks import truncate_logs

    if not resume:
        if (run_dir / "progress.csv").exists():
            raise ConfigError(f"{run_dir} already holds a run; use --resume to continue it or choose another --out")
        return cfg, curriculum, init, None
    plan = plan_resume(run_dir, steps)
    cfg, curriculum, init = _resumed_config(run_dir, cfg, curriculum, init)
    if plan.finished:
        return cfg, curriculum, init, plan
    if plan.target != cfg.steps:
        cfg = replace(cfg, steps=plan.target)
        saved = json.loads((run_dir / "config.json").read_text())
        write_json(run_dir / "config.json", {**saved, "finetune": to_dict(cfg)})
    if plan.checkpoint is None:
        # Stopped before its first checkpoint: nothing to continue from, so the run starts over (its settings kept).
        echo(f"{run_dir} has no checkpoint yet (it stopped before the first): starting it again from step 0")
        _clear_run(run_dir)
    else:
        remove_temporaries(run_dir)
        remove_temporaries(run_dir / "checkpoints")
        truncate_logs(run_dir, plan.checkpoint.step)
    return cfg, curriculum, init, plan


def _new_run(s: Session, curriculum: Curriculum) -> None:
    """Create a fresh run's folder with its ``config.json`` and ``meta.json`` (after its model was built, so that
    an --init that does not fit leaves none)."""
    cfg, init_path = s.cfg, s.init_path
    s.run_dir.mkdir(parents=True, exist_ok=True)
    resolved = {
        "format": CONFIG_FORMAT,
        "finetune": to_dict(cfg),
        "curriculum": curriculum.to_dict(),
        "init": None if init_path is None else str(init_path),
    }
    write_json(s.run_dir / "config.json", resolved)
    meta = run_metadata(
        seed=cfg.seed,
        env_seeds=[cfg.seed + i for i in range(cfg.ppo.n_envs)],
        init_sha256=None if init_path is None else file_sha256(init_path),
    )
    write_json(s.run_dir / "meta.json", meta)


def _learn(s: Session, callbacks: Any, stop: Any, fresh: bool, echo: Callable[[str], None]) -> None:
    """``model.learn`` to ``cfg.steps``; Ctrl-C writes a checkpoint, says how to continue and re-raises."""
    remaining = s.cfg.steps - s.model.num_timesteps
    with _sigint_stops(stop):
        if remaining > 0:
            try:
                s.model.learn(
                    total_timesteps=remaining,
                    callback=callbacks,
                    reset_num_timesteps=fresh,
                    tb_log_name="ppo",
                    progress_bar=False,
                )
            except KeyboardInterrupt:
                if not stop.interrupted:
                    raise
                stop.undo_update(s.model)
                for cb in callbacks.callbacks:
                    cb.on_training_end()
        stop.settle(s.model)
        if stop.interrupted:
            if s.saved != s.model.num_timesteps:
                s.save_checkpoint()
            echo(f"stopped at step {s.model.num_timesteps}; `demo-rl finetune --out {s.run_dir} --resume` continues")
            raise KeyboardInterrupt
        if stop.reason == "time":
            echo(f"stopped at the {stop.limit_s / 60:g}-minute limit after {s.model.num_timesteps} steps")
        if s.saved != s.model.num_timesteps:  # (it is when a run resumes from its final checkpoint)
            s.save_checkpoint()


def _finish(s: Session, echo: Callable[[str], None]) -> Path:
    """The final model, the curriculum history, the diagnostics and the curve."""
    from demo_rl.finetune.diagnostics import summarise, summary_lines

    final = save_model(s.model, s.run_dir / "model.zip", model_card(s.cfg, s.model, s.init_path))
    write_json(s.run_dir / "curriculum_history.json", s.tracker.state.history)
    summary = summarise(s.run_dir, s.cfg)
    write_json(s.run_dir / "diagnostics.json", summary)
    for line in summary_lines(summary):
        echo(line)
    return final


def finetune(
    cfg: FinetuneConfig,
    curriculum: Curriculum,
    out: str | Path,
    *,
    init: str | Path | None = None,
    resume: bool = False,
    steps: int | None = None,
    demos: tuple[np.ndarray, np.ndarray] | None = None,
    progress_bar: bool = True,
    echo: Callable[[str], None] = print,
    max_minutes: float | None = None,
) -> Path:
    """Train (or continue training) and return the path of the final model.

    Args:
        cfg: the run's settings (a resumed run keeps those it started with, its ``config.json``).
        curriculum: the lessons (a resumed run keeps its own).
        out: the run folder.
        init: a pretrained policy (model zip or run folder) to start from; None: from scratch.
        resume: continue the run in ``out`` from its last checkpoint (:func:`plan_resume`; a finished run is left
            as it is).
        steps: with ``resume``, a new total (None: the run's own; below the steps done is an error).
        demos: (observations, actions) for the BC regulariser.
        progress_bar: show a progress bar.
        echo: where messages go.
        max_minutes: cap on the run's total training time (including earlier sessions of a resumed run):
            training stops at the first env step past it and the run is finalised as if ``steps`` were reached.

    Ctrl-C (SIGINT) writes a checkpoint at the step reached, says how to continue and raises KeyboardInterrupt.
    """
    import torch as th

    from demo_rl.finetune.callbacks import StopCallback

    run_dir = Path(out)
    cfg, curriculum, init, plan = _start(run_dir, cfg, curriculum, init, resume, steps, echo)
    if plan is not None and plan.finished:
        echo(plan.line(run_dir))
        return run_dir / "model.zip"
    latest = None if plan is None else plan.checkpoint
    init_path = policy_file(init) if init is not None else None
    cfg = replace(cfg, warmup=cfg.warmup.resolved(init_path is not None))
    inputs = RunInputs(init_path, demos, 0 if latest is None else latest.step, echo)
    extras = extras_for(cfg, inputs)
    if cfg.init_std is not None and init is None:
        raise ConfigError("init_std sets a pretrained policy's std and needs --init (from scratch: ppo.log_std_init)")
    th.set_num_threads(cfg.ppo.torch_threads)
    tracker = CurriculumTracker(curriculum)
    s = Session(cfg, run_dir, init_path, tracker, build_envs(cfg, tracker, extras), extras)
    s.model = build_model(cfg, s.envs.train_env, run_dir, init_path, demos, extras)
    if latest is None:
        _new_run(s, curriculum)
    else:
        resume_model(s, latest)
        echo(f"{plan.line(run_dir) if plan else ''} (lesson {tracker.lesson.name})")
    s.t_start = time.perf_counter()
    stop = StopCallback(None if max_minutes is None else 60.0 * max_minutes, s.wall_offset)
    callbacks = build_callbacks(s, stop, progress_bar=progress_bar, echo=echo)
    if latest is not None:
        s.cur_cb.restore_window(read_state(latest).get("window", {}))
    try:
        _learn(s, callbacks, stop, latest is None, echo)
        final = _finish(s, echo)
    except OSError as exc:  # a full disk while logging or finishing; the checkpoints are whole
        if not is_disk_full(exc):
            raise
        raise output_error(exc.filename or run_dir, exc, s.kept()) from None
    try:
        from demo_rl.finetune.curve import plot_progress

        plot_progress(run_dir / "progress.csv", run_dir / "curve.png")
    except Exception as exc:  # a missing plot must not lose a trained model
        echo(f"warning: could not draw the training curve ({exc})")
    s.envs.train_env.close()
    return final


__all__ = [
    "ResumePlan",
    "Session",
    "TrainingEnvs",
    "build_callbacks",
    "build_envs",
    "build_model",
    "finetune",
    "plan_resume",
    "resume_model",
]
