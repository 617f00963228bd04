"""``finetune()``: PPO under a curriculum, from scratch or from a pretrained policy, resumable.

A run is built in three places, each once: :func:`build_envs` (the vectorised training envs: lessons, the
residual base, GAIL's reward), :func:`build_model` (a fresh PPO, from the ``--init`` policy's card and weights)
or :func:`resume_model` (the last checkpoint), and :func:`build_callbacks` (curriculum, progress, checkpoints,
evaluation, GAIL, the wall clock).

Run folder::

    RUN_DIR/config.json        resolved FinetuneConfig + curriculum + init, written at start
    RUN_DIR/meta.json          versions, git SHA, command, seeds, init policy hash
    RUN_DIR/progress.csv|jsonl one row per rollout: steps, lesson, success rate, return, time per episode, diag/, fps
    RUN_DIR/eval.csv           the held-out evaluations (``eval_every``): deterministic and sampled policy
    RUN_DIR/diagnostics.json   why PPO does (not) improve: critic, action std, KL to the start, det/sampled gap
    RUN_DIR/tb/                TensorBoard logs
    RUN_DIR/checkpoints/       step_<N>.zip (model + optimiser + card) and step_<N>.json (curriculum, RNG, counters)
    RUN_DIR/model.zip          the final model: a model zip with its card (no optimiser state)
    RUN_DIR/curve.png          the training curve
"""

from __future__ import annotations

import json
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.config import to_dict
from demo_rl.errors import ConfigError, ModelError
from demo_rl.finetune.config import FinetuneConfig
from demo_rl.finetune.curriculum import Curriculum, CurriculumState, CurriculumTracker
from demo_rl.policies.card import ModelCard, check_card_fits
from demo_rl.policies.loader import load_policy, policy_file, save_model
from demo_rl.policies.ppo import make_ppo, set_action_std
from demo_rl.runinfo import (
    file_sha256,
    git_sha,
    is_disk_full,
    output_error,
    remove_temporaries,
    run_metadata,
    write_json,
)


def _latest_checkpoint(run_dir: Path) -> tuple[Path, Path] | None:
    ck = run_dir / "checkpoints"
    if not ck.is_dir():
        return None
    steps = sorted(_checkpoint_step(p) for p in ck.glob("step_*.zip") if (ck / f"{p.stem}.json").exists())
    if not steps:
        return None
    return ck / f"step_{steps[-1]}.zip", ck / f"step_{steps[-1]}.json"


@dataclass
class TrainingEnvs:
    """The vectorised training envs of a run.

    Attributes:
        venv: the lesson-wrapped envs in one process.
        wrappers: ``venv``'s envs (the lesson wrappers), whose RNG states checkpoints keep.
        train_env: what PPO steps: ``venv``, or its GAIL-reward wrapper.
        gail: the GAIL-reward wrapper, if the run keeps GAIL's reward.
        jsrl_schedule: the step count the envs' Jump-Start RL wrappers fade by, if the run has them.
    """

    venv: Any
    wrappers: list[Any]
    train_env: Any
    gail: Any = None
    jsrl_schedule: Any = None


def build_envs(
    cfg: FinetuneConfig, tracker: CurriculumTracker, init_path: Path | None, echo: Callable[[str], None]
) -> TrainingEnvs:
    """The training envs: ``cfg.ppo.n_envs`` envs of the lesson the tracker gives, with the residual base if any,
    and GAIL's frozen discriminator reward if ``cfg.gail_reward`` asks for it."""
    from demo_rl.finetune.vec import LeanDummyVecEnv, make_env_fns

    schedule = None
    if cfg.jsrl.enabled:
        from demo_rl.finetune.jsrl import JumpStartSchedule

        schedule = JumpStartSchedule()
    options = cfg.train_env_options()
    fns = make_env_fns(cfg.vehicle, cfg.ppo.n_envs, tracker, cfg.seed, options, cfg.residual, cfg.jsrl, schedule)
    venv = LeanDummyVecEnv(fns)
    envs = TrainingEnvs(venv=venv, wrappers=list(venv.envs), train_env=venv, jsrl_schedule=schedule)
    if cfg.gail_reward.strength > 0:
        from demo_rl.finetune.gail_reward import find_reward_net, load_reward_net, wrap_with_gail_reward

        net_path = find_reward_net(cfg.gail_reward, init_path)
        net = load_reward_net(net_path, venv.observation_space, venv.action_space)
        envs.gail = wrap_with_gail_reward(venv, net, cfg.gail_reward.strength)
        envs.train_env = envs.gail
        echo(f"GAIL reward from {net_path}, strength {cfg.gail_reward.strength}")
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
    cfg: FinetuneConfig, venv: Any, run_dir: Path, init_path: Path | None, demos: tuple[np.ndarray, np.ndarray] | None
) -> Any:
    """A fresh :class:`DemoPPO`, optionally initialised from a pretrained policy."""
    from demo_rl.finetune.ppo import DemoPPO

    reg = cfg.regulariser
    model = make_ppo(
        cfg.ppo,
        venv,
        cfg.seed,
        algo=DemoPPO,
        tensorboard_log=str(run_dir / "tb"),
        warmup_rollouts=cfg.warmup.rollouts,
        regulariser="none",
        reg_strength=reg.strength,
        reg_fade_steps=reg.fade_steps,
        reg_batch_size=reg.batch_size,
        demo_obs=None if demos is None else demos[0],
        demo_acts=None if demos is None else demos[1],
    )
    if init_path is not None:
        load_pretrained_policy(model, init_path, cfg)
        if cfg.init_std is not None:
            set_action_std(model.policy, cfg.init_std)
    model.regulariser = reg.kind
    if reg.kind == "kl" or init_path is not None:  # the KL term's reference, and diag/kl_to_start's start policy
        model.snapshot_reference_policy()
    return model


def load_pretrained_policy(model: Any, path: Path, cfg: FinetuneConfig) -> None:
    """Copy the weights of the model zip at ``path`` into ``model.policy``, after checking its card against
    ``cfg`` (vehicle, observation, residual setting, action head) and its weights' shapes against the network."""
    from demo_rl.policies.ensemble import is_ensemble_file

    if is_ensemble_file(path):
        raise ModelError(
            f"{path}: an ensemble of policies cannot be fine-tuned; distil it first (pretrain --method dagger "
            "--expert ENSEMBLE.zip) or pass one of its members as --init"
        )
    src = load_policy(path, str(path))
    check_card_fits(
        src.card,
        str(path),
        vehicle=cfg.vehicle,
        observation=cfg.observation,
        residual=cfg.residual,
        action_head=cfg.ppo.action_head,
    )
    mine, theirs = model.policy.state_dict(), src.policy.state_dict()
    for k, v in mine.items():
        if k not in theirs or tuple(theirs[k].shape) != tuple(v.shape):
            got = tuple(theirs[k].shape) if k in theirs else "missing"
            raise ModelError(f"{path}: parameter {k} is {got}, expected {tuple(v.shape)} (net_arch differs)")
    model.policy.load_state_dict(theirs)


def _checkpoint_step(path: Path) -> int:
    """The env step count in a checkpoint's name (``step_<N>.zip`` / ``.json``)."""
    return int(path.stem.split("_")[1])


def _resumed_config(
    run_dir: Path, cfg: FinetuneConfig, curriculum: Curriculum, init: str | Path | None
) -> tuple[FinetuneConfig, Curriculum, str | Path | None]:
    """A resumed run keeps the settings it started with (``config.json``); only ``steps`` comes from ``cfg``."""
    import dataclasses

    from demo_rl.config import from_dict

    path = run_dir / "config.json"
    if not path.exists():
        return cfg, curriculum, init
    saved = json.loads(path.read_text())
    raw = dict(saved["finetune"])
    # runs from before these fields trained on the paper's reward and task
    for key in ("progress_reward", "stall_timeout_s", "stall_penalty"):
        raw.setdefault(key, 0.0)
    started = from_dict(FinetuneConfig, raw, where=str(path))
    cur = from_dict(Curriculum, saved["curriculum"], where=f"{path} (curriculum)")
    return dataclasses.replace(started, steps=cfg.steps), cur, init if init is not None else saved.get("init")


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


def _rng_state(wrappers: list[Any]) -> dict[str, Any]:
    """Every RNG of the run: Python's, numpy's and torch's global ones (whole: numpy's position in its key and
    cached Gaussian too, which SB3's minibatch permutations depend on), each env's, each lesson draw's and each
    Jump-Start RL wrapper's."""
    import torch as th

    _, key, pos, has_gauss, gauss = np.random.get_state(legacy=True)  # noqa: NPY002 (SB3 uses it)
    _, py_state, py_gauss = random.getstate()
    return {
        "python": list(py_state),
        "python_gauss": py_gauss,
        "numpy": np.asarray(key).tolist(),
        "numpy_pos": int(pos),
        "numpy_gauss": [int(has_gauss), float(gauss)],
        "torch": th.get_rng_state().tolist(),
        "envs": [w.unwrapped.np_random.bit_generator.state for w in wrappers],
        "lesson_rngs": [w.rng.bit_generator.state for w in wrappers],
        "jsrl_rngs": [None if w.jump_start is None else w.jump_start.rng.bit_generator.state for w in wrappers],
    }


def _restore_rng(state: dict[str, Any], wrappers: list[Any]) -> None:
    """Restore what :func:`_rng_state` saved (checkpoints from before ``numpy_pos`` restart numpy's key at its
    end, as they always did)."""
    import torch as th

    th.set_rng_state(th.tensor(state["torch"], dtype=th.uint8))
    has_gauss, gauss = state.get("numpy_gauss", (0, 0.0))
    key = np.array(state["numpy"], dtype=np.uint32)
    np.random.set_state(("MT19937", key, int(state.get("numpy_pos", 624)), int(has_gauss), float(gauss)))  # noqa: NPY002
    random.setstate((3, tuple(state["python"]), state.get("python_gauss")))
    for w, s, ls in zip(wrappers, state["envs"], state["lesson_rngs"], strict=True):
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = s
        w.unwrapped._np_random = gen
        lr = np.random.Generator(np.random.PCG64())
        lr.bit_generator.state = ls
        w.rng = lr
    for w, js in zip(wrappers, state.get("jsrl_rngs", [None] * len(wrappers)), strict=True):
        if js is not None and w.jump_start is not None:
            gen = np.random.Generator(np.random.PCG64())
            gen.bit_generator.state = js
            w.jump_start.rng = gen


def resume_model(
    cfg: FinetuneConfig,
    envs: TrainingEnvs,
    run_dir: Path,
    checkpoint: tuple[Path, Path],
    init_path: Path | None,
    demos: tuple[np.ndarray, np.ndarray] | None,
    tracker: CurriculumTracker,
) -> tuple[Any, float]:
    """The model of the run's last ``checkpoint`` (a zip of this run's own, with its optimiser), with the
    curriculum, RNG states, GAIL normalisation and KL reference restored; returns it and the wall time so far."""
    import torch as th

    from demo_rl.finetune.ppo import DemoPPO

    zip_path, state_path = checkpoint
    state = json.loads(state_path.read_text())
    model = DemoPPO.load(zip_path, env=envs.train_env, device="cpu", tensorboard_log=str(run_dir / "tb"))
    if demos is not None:
        model._demo_obs = th.as_tensor(demos[0], dtype=th.float32)
        model._demo_acts = th.as_tensor(demos[1], dtype=th.float32)
    if model.regulariser == "kl" or init_path is not None:  # the reference again: --init, or the seed's fresh policy
        ref = build_model(cfg, envs.venv, run_dir, init_path, None)
        model._reference_policy = ref.policy
        for p_ in model._reference_policy.parameters():
            p_.requires_grad_(False)
    tracker.state = CurriculumState.from_dict(state["curriculum"])
    episodes = state.get("episodes")
    if episodes is not None and len(episodes) == len(envs.wrappers) and all(e is not None for e in episodes):
        # Rebuild every env's episode in progress (its reset, then its actions), then restore the RNGs the
        # replay consumed: the run continues exactly where the checkpoint was taken.
        venv = envs.venv
        for i, (w, rec) in enumerate(zip(envs.wrappers, episodes, strict=True)):
            venv._save_obs(i, w.replay(rec))
        _restore_rng(state["rng"], envs.wrappers)
        venv._reset_seeds()
        model._last_obs = venv._obs_from_buf().copy()
        model._last_episode_starts = np.asarray(state["episode_starts"], dtype=bool)
        if envs.gail is not None:
            envs.gail._old_obs = model._last_obs
    else:  # a checkpoint of an older demo-rl: the envs start new episodes
        _restore_rng(state["rng"], envs.wrappers)
        envs.venv._reset_seeds()
        model._last_obs = envs.train_env.reset()
        model._last_episode_starts = np.ones((envs.venv.num_envs,), dtype=bool)
    if "reg_gen" in state["rng"]:  # the BC regulariser's demo draws
        model._reg_gen.set_state(th.tensor(state["rng"]["reg_gen"], dtype=th.uint8))
    if envs.gail is not None and "gail_rms" in state:
        from demo_rl.finetune.gail_reward import restore_rms

        restore_rms(envs.gail, state["gail_rms"])
    return model, float(state.get("wall_s", 0.0))


def build_callbacks(
    cfg: FinetuneConfig,
    run_dir: Path,
    tracker: CurriculumTracker,
    envs: TrainingEnvs,
    save_checkpoint: Callable[[], None],
    *,
    wall_offset: float,
    progress_bar: bool,
    max_minutes: float | None,
    echo: Callable[[str], None],
) -> tuple[Any, Any]:
    """The run's SB3 callbacks, and the wall-clock one (None without ``max_minutes``) to ask if it stopped."""
    from stable_baselines3.common.callbacks import CallbackList

    from demo_rl.finetune.callbacks import (
        CheckpointCallback,
        CurriculumCallback,
        EvalCallback,
        ProgressCallback,
        WallClockCallback,
    )
    from demo_rl.finetune.diagnostics import DiagnosticsCallback

    cur_cb = CurriculumCallback(tracker, echo=echo)
    diag_cb = DiagnosticsCallback(echo=echo)
    progress = ProgressCallback(
        run_dir, cur_cb, cfg.steps, progress_bar=progress_bar, wall_offset=wall_offset, diagnostics=diag_cb.row
    )
    cbs: list[Any] = [
        cur_cb,
        diag_cb,
        progress,
        CheckpointCallback(cfg.checkpoint_every, save_checkpoint),
    ]
    if cfg.eval_every > 0:
        cbs.append(EvalCallback(run_dir, cfg))
    if envs.gail is not None:
        from demo_rl.finetune.gail_reward import GAILRewardCallback

        cbs.append(GAILRewardCallback(envs.gail, cfg.gail_reward))
    if envs.jsrl_schedule is not None:
        from demo_rl.finetune.jsrl import JumpStartCallback

        cbs.append(JumpStartCallback(envs.jsrl_schedule))
    clock = None
    if max_minutes is not None:
        clock = WallClockCallback(60.0 * max_minutes, wall_offset)
        cbs.append(clock)
    return CallbackList(cbs), clock


def _check_start(
    cfg: FinetuneConfig, run_dir: Path, resume: bool, init: str | Path | None, start: int, demos: Any
) -> None:
    if not resume and (run_dir / "progress.csv").exists():
        raise ConfigError(f"{run_dir} already holds a run; use --resume to continue it or choose another --out")
    # The BC term needs the demos only while its weight is still above zero (it fades to 0 at fade_steps).
    if cfg.regulariser.kind == "bc" and demos is None and cfg.steps > start and start < cfg.regulariser.fade_steps:
        raise ConfigError("regulariser.kind = bc needs demonstrations (--demos)")
    if cfg.regulariser.kind == "kl" and init is None and not cfg.residual.enabled:
        raise ConfigError("regulariser.kind = kl needs a pretrained policy (--init) or a residual base")
    if cfg.init_std is not None and init is None:
        raise ConfigError("init_std sets a pretrained policy's std and needs --init (from scratch: ppo.log_std_init)")


def finetune(
    cfg: FinetuneConfig,
    curriculum: Curriculum,
    out: str | Path,
    *,
    init: str | Path | None = None,
    resume: bool = False,
    demos: tuple[np.ndarray, np.ndarray] | None = None,
    progress_bar: bool = True,
    echo: Callable[[str], None] = print,
    max_minutes: float | None = None,
) -> Path:
    """Train (or continue training) and return the path of the final model.

    Args:
        cfg: the run's settings (a resumed run keeps those it started with; only ``steps`` applies).
        curriculum: the lessons.
        out: the run folder.
        init: a pretrained policy (model zip or run folder) to start from; None: from scratch.
        resume: continue the run in ``out`` from its last checkpoint.
        demos: (observations, actions) for the BC regulariser.
        progress_bar: show a progress bar.
        echo: where messages go.
        max_minutes: cap on the run's total training time (including earlier sessions of a resumed run):
            training stops at the first env step past it and the run is finalised as if ``steps`` were reached.
    """
    import torch as th

    from demo_rl.finetune.callbacks import CurriculumCallback, truncate_logs

    run_dir = Path(out)
    latest = _latest_checkpoint(run_dir) if resume else None
    restart = resume and latest is None
    if restart and not (run_dir / "config.json").exists():
        raise ConfigError(f"{run_dir}: nothing to resume (no checkpoints/step_*.zip with its .json)")
    if resume:
        cfg, curriculum, init = _resumed_config(run_dir, cfg, curriculum, init)
    _check_start(cfg, run_dir, resume, init, _checkpoint_step(latest[0]) if latest else 0, demos)
    if restart:
        # Stopped before its first checkpoint: nothing to continue from, so the run starts over (its settings kept).
        echo(f"{run_dir} has no checkpoint yet (it stopped before the first): starting it again from step 0")
        _clear_run(run_dir)
    elif latest is not None:
        remove_temporaries(run_dir)
        remove_temporaries(run_dir / "checkpoints")
        truncate_logs(run_dir, _checkpoint_step(latest[0]))
    init_path = policy_file(init) if init is not None else None
    th.set_num_threads(cfg.ppo.torch_threads)

    tracker = CurriculumTracker(curriculum)
    envs = build_envs(cfg, tracker, init_path, echo)
    if latest is None:
        # A fresh run's model is built before its folder exists, so that an --init that does not fit leaves none.
        model = build_model(cfg, envs.train_env, run_dir, init_path, demos)
        run_dir.mkdir(parents=True, exist_ok=True)
        resolved = {
            "finetune": to_dict(cfg),
            "curriculum": curriculum.to_dict(),
            "init": None if init_path is None else str(init_path),
        }
        write_json(run_dir / "config.json", resolved)
        meta = run_metadata(
            seed=cfg.seed,
            env_seeds=[cfg.seed + i for i in range(cfg.ppo.n_envs)],
            init_sha256=None if init_path is None else file_sha256(init_path),
        )
        write_json(run_dir / "meta.json", meta)
        wall_offset = 0.0
    else:
        model, wall_offset = resume_model(cfg, envs, run_dir, latest, init_path, demos, tracker)
        echo(f"resuming {run_dir} from step {model.num_timesteps} (lesson {tracker.lesson.name})")

    t_start = time.perf_counter()
    from demo_rl.finetune.gail_reward import rms_state

    saved = [None if latest is None else _checkpoint_step(latest[0])]  # the last checkpoint on disk

    def kept() -> str:
        if saved[0] is None:
            return "no checkpoint was written yet: free some space and start again (finetune --resume)"
        return f"the checkpoint of step {saved[0]} is kept: free some space and continue with finetune --resume"

    def save_checkpoint() -> None:
        ck = run_dir / "checkpoints"
        n = model.num_timesteps
        state = {
            "steps": n,
            "curriculum": tracker.state.to_dict(),
            "rng": {**_rng_state(envs.wrappers), "reg_gen": model._reg_gen.get_state().tolist()},
            "wall_s": wall_offset + time.perf_counter() - t_start,
            "episodes": [w.episode_record() for w in envs.wrappers],
            "episode_starts": np.asarray(model._last_episode_starts, dtype=bool).tolist(),
            "window": cur_cb.window_state(),
            **({} if envs.gail is None else {"gail_rms": rms_state(envs.gail)}),
        }
        # The zip first, then the .json that makes the pair a checkpoint (_latest_checkpoint needs both); each
        # is written atomically, so a kill leaves the previous checkpoint the latest.
        path = ck / f"step_{n}.zip"
        try:
            save_model(model, path, model_card(cfg, model, init_path), keep_optimizer=True)
            path = ck / f"step_{n}.json"
            write_json(path, state)
        except OSError as exc:
            raise output_error(path, exc, kept()) from None
        saved[0] = n

    callbacks, clock = build_callbacks(
        cfg,
        run_dir,
        tracker,
        envs,
        save_checkpoint,
        wall_offset=wall_offset,
        progress_bar=progress_bar,
        max_minutes=max_minutes,
        echo=echo,
    )
    cur_cb = next(c for c in callbacks.callbacks if isinstance(c, CurriculumCallback))
    if latest is not None:
        cur_cb.restore_window(json.loads(latest[1].read_text()).get("window", {}))
    remaining = cfg.steps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=callbacks,
                reset_num_timesteps=latest is None,
                tb_log_name="ppo",
                progress_bar=False,
            )
        if clock is not None and clock.stopped:
            echo(f"stopped at the {max_minutes:g}-minute limit after {model.num_timesteps} steps")
        if saved[0] != model.num_timesteps:  # (it is when a run resumes from its final checkpoint)
            save_checkpoint()
        final = save_model(model, run_dir / "model.zip", model_card(cfg, model, init_path))
        write_json(run_dir / "curriculum_history.json", tracker.state.history)
        from demo_rl.finetune.diagnostics import summarise, summary_lines

        summary = summarise(run_dir, cfg)
        write_json(run_dir / "diagnostics.json", summary)
        for line in summary_lines(summary):
            echo(line)
    except OSError as exc:  # a full disk while logging or finishing; the checkpoints are whole
        if not is_disk_full(exc):
            raise
        raise output_error(exc.filename or run_dir, exc, kept()) from None
    try:
        from demo_rl.finetune.curve import plot_progress

        plot_progress(run_dir / "progress.csv", run_dir / "curve.png")
    except Exception as exc:  # a missing plot must not lose a trained model
        echo(f"warning: could not draw the training curve ({exc})")
    envs.train_env.close()
    return final


__all__ = ["build_callbacks", "build_envs", "build_model", "finetune", "load_pretrained_policy", "resume_model"]
