"""``finetune()``: PPO under a curriculum, from scratch or from a pretrained policy, resumable.

Run folder::

    RUN_DIR/config.json        resolved FinetuneConfig + curriculum + init, written at start
    RUN_DIR/meta.json          versions, git SHA, command, seeds, init policy hash
    RUN_DIR/progress.csv|jsonl one row per rollout: steps, lesson, success rate, return, time per episode, fps
    RUN_DIR/tb/                TensorBoard logs
    RUN_DIR/checkpoints/       step_<N>.zip (model + optimiser) and step_<N>.json (curriculum, RNG, counters)
    RUN_DIR/model.zip          the final model (loads with stable_baselines3.PPO.load)
    RUN_DIR/curve.png          the training curve
"""

from __future__ import annotations

import json
import random
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.config import to_dict
from demo_rl.errors import ConfigError, ModelError
from demo_rl.finetune.config import FinetuneConfig
from demo_rl.finetune.curriculum import Curriculum, CurriculumState, CurriculumTracker
from demo_rl.policy import (
    OBSERVATION_ATTR,
    describe_clock,
    load_ppo,
    make_ppo,
    policy_file,
    set_action_std,
    standstill_clock,
    tag_observation,
)
from demo_rl.residual import describe_residual, residual_of, tag_residual
from demo_rl.runinfo import file_sha256, run_metadata, write_json


def _latest_checkpoint(run_dir: Path) -> tuple[Path, Path] | None:
    ck = run_dir / "checkpoints"
    if not ck.is_dir():
        return None
    steps = sorted(_checkpoint_step(p) for p in ck.glob("step_*.zip") if (ck / f"{p.stem}.json").exists())
    if not steps:
        return None
    return ck / f"step_{steps[-1]}.zip", ck / f"step_{steps[-1]}.json"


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
    tag_observation(model, cfg.obs_options())
    tag_residual(model, cfg.residual)
    if init_path is not None:
        load_pretrained_policy(model, init_path)
        if cfg.init_std is not None:
            set_action_std(model.policy, cfg.init_std)
    model.regulariser = reg.kind
    if reg.kind == "kl":
        model.snapshot_reference_policy()
    return model


def load_pretrained_policy(model: Any, path: Path) -> None:
    """Copy the actor-critic weights of the SB3 zip at ``path`` into ``model.policy`` (shapes must match)."""
    from demo_rl.ensemble import is_ensemble_file

    if is_ensemble_file(path):
        raise ModelError(
            f"{path}: an ensemble of policies cannot be fine-tuned; distil it first (pretrain --method dagger "
            "--expert ENSEMBLE.zip) or pass one of its members as --init"
        )
    src = load_ppo(path, str(path), what="pretrained policy")
    theirs, mine = residual_of(src), residual_of(model)
    if theirs != mine:
        raise ModelError(
            f"{path}: the policy is {describe_residual(theirs)}, the fine-tuning config trains "
            f"{describe_residual(mine)} (set residual to match)"
        )
    if src.observation_space.shape != model.observation_space.shape:
        raise ModelError(
            f"{path}: the policy observes {src.observation_space.shape}, the env "
            f"{model.observation_space.shape} (another vehicle or observation layout? lidar, previous_action "
            f"and standstill_time must be the same as in pretraining)"
        )
    from demo_rl.mixture import is_mixture

    theirs_clock, mine_clock = standstill_clock(src), standstill_clock(model)
    if getattr(model, OBSERVATION_ATTR, {}).get("standstill_time") and theirs_clock != mine_clock:
        raise ModelError(
            f"{path}: the policy's standstill clock has {describe_clock(theirs_clock)}, the fine-tuning config's "
            f"{describe_clock(mine_clock)} (set standstill_hold and standstill_scale as in pretraining)"
        )
    heads = {True: "mixture", False: "gaussian"}
    if is_mixture(src.policy) != is_mixture(model.policy):
        raise ModelError(
            f"{path}: the policy has a {heads[is_mixture(src.policy)]} action head, the fine-tuning config a "
            f"{heads[is_mixture(model.policy)]} one (set ppo.action_head to match pretraining)"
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


def _rng_state(wrappers: list[Any]) -> dict[str, Any]:
    import torch as th

    return {
        "python": list(random.getstate()[1]),
        "numpy": np.random.get_state(legacy=True)[1].tolist(),  # type: ignore[index]  # noqa: NPY002 (SB3 uses it)
        "torch": th.get_rng_state().tolist(),
        "envs": [w.unwrapped.np_random.bit_generator.state for w in wrappers],
        "lesson_rngs": [w.rng.bit_generator.state for w in wrappers],
    }


def _restore_rng(state: dict[str, Any], wrappers: list[Any]) -> None:
    import torch as th

    th.set_rng_state(th.tensor(state["torch"], dtype=th.uint8))
    np.random.set_state(("MT19937", np.array(state["numpy"], dtype=np.uint32), 624, 0, 0.0))  # noqa: NPY002
    random.setstate((3, tuple(state["python"]), None))
    for w, s, ls in zip(wrappers, state["envs"], state["lesson_rngs"], strict=True):
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = s
        w.unwrapped._np_random = gen
        lr = np.random.Generator(np.random.PCG64())
        lr.bit_generator.state = ls
        w.rng = lr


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

    ``max_minutes`` caps the run's total training time (including earlier sessions of a resumed run): training
    stops at the first env step past it and the run is finalised as if ``steps`` had been reached.
    """
    import torch as th
    from stable_baselines3.common.callbacks import CallbackList

    from demo_rl.finetune.callbacks import (
        CheckpointCallback,
        CurriculumCallback,
        EvalCallback,
        ProgressCallback,
        WallClockCallback,
    )
    from demo_rl.finetune.vec import LeanDummyVecEnv, make_env_fns

    run_dir = Path(out)
    latest = _latest_checkpoint(run_dir) if resume else None
    if resume and latest is None:
        raise ConfigError(f"{run_dir}: nothing to resume (no checkpoints/step_*.zip with its .json)")
    if not resume and (run_dir / "progress.csv").exists():
        raise ConfigError(f"{run_dir} already holds a run; use --resume to continue it or choose another --out")
    if latest is not None:
        cfg, curriculum, init = _resumed_config(run_dir, cfg, curriculum, init)
    start = _checkpoint_step(latest[0]) if latest else 0
    # The BC term needs the demos only while its weight is still above zero (it fades to 0 at fade_steps).
    if cfg.regulariser.kind == "bc" and demos is None and cfg.steps > start and start < cfg.regulariser.fade_steps:
        raise ConfigError("regulariser.kind = bc needs demonstrations (--demos)")
    if cfg.regulariser.kind == "kl" and init is None and not cfg.residual.enabled:
        raise ConfigError("regulariser.kind = kl needs a pretrained policy (--init) or a residual base")
    if cfg.init_std is not None and init is None:
        raise ConfigError("init_std sets a pretrained policy's std and needs --init (from scratch: ppo.log_std_init)")
    init_path = policy_file(init) if init is not None else None
    th.set_num_threads(cfg.ppo.torch_threads)

    tracker = CurriculumTracker(curriculum)
    fns = make_env_fns(cfg.vehicle, cfg.ppo.n_envs, tracker, cfg.seed, cfg.train_env_options(), cfg.residual)
    venv = LeanDummyVecEnv(fns)
    wrappers = list(venv.envs)
    train_env: Any = venv
    gail_wrapper = None
    if cfg.gail_reward.strength > 0:
        from demo_rl.finetune.gail_reward import find_reward_net, load_reward_net, wrap_with_gail_reward

        net_path = find_reward_net(cfg.gail_reward, init_path)
        net = load_reward_net(net_path, venv.observation_space, venv.action_space)
        gail_wrapper = wrap_with_gail_reward(venv, net, cfg.gail_reward.strength)
        train_env = gail_wrapper
        echo(f"GAIL reward from {net_path}, strength {cfg.gail_reward.strength}")
    # A fresh run's model is built before its folder exists, so that an --init that does not fit leaves none.
    fresh_model: Any = build_model(cfg, train_env, run_dir, init_path, demos) if latest is None else None
    run_dir.mkdir(parents=True, exist_ok=True)

    if latest is None:
        resolved = {
            "finetune": to_dict(cfg),
            "curriculum": curriculum.to_dict(),
            "init": None if init_path is None else str(init_path),
        }
        write_json(run_dir / "config.json", resolved)
        write_json(
            run_dir / "meta.json",
            run_metadata(
                seed=cfg.seed,
                env_seeds=[cfg.seed + i for i in range(cfg.ppo.n_envs)],
                init_sha256=None if init_path is None else file_sha256(init_path),
            ),
        )
        model = fresh_model
        wall_offset = 0.0
        reset = True
    else:
        from demo_rl.finetune.ppo import DemoPPO

        zip_path, state_path = latest
        state = json.loads(state_path.read_text())
        model = DemoPPO.load(zip_path, env=train_env, device="cpu", tensorboard_log=str(run_dir / "tb"))
        if demos is not None:
            model._demo_obs = th.as_tensor(demos[0], dtype=th.float32)
            model._demo_acts = th.as_tensor(demos[1], dtype=th.float32)
        if model.regulariser == "kl":  # the reference again: the --init policy, or the seed's fresh policy
            ref = build_model(cfg, venv, run_dir, init_path, None)
            model._reference_policy = ref.policy
            for p_ in model._reference_policy.parameters():
                p_.requires_grad_(False)
        tracker.state = CurriculumState.from_dict(state["curriculum"])
        _restore_rng(state["rng"], wrappers)
        venv._reset_seeds()
        if gail_wrapper is not None and "gail_rms" in state:
            from demo_rl.finetune.gail_reward import restore_rms

            restore_rms(gail_wrapper, state["gail_rms"])
        model._last_obs = train_env.reset()
        model._last_episode_starts = np.ones((venv.num_envs,), dtype=bool)
        wall_offset = float(state.get("wall_s", 0.0))
        reset = False
        echo(f"resuming {run_dir} from step {model.num_timesteps} (lesson {tracker.lesson.name})")

    t_start = time.perf_counter()
    from demo_rl.finetune.gail_reward import rms_state

    def save_checkpoint() -> None:
        ck = run_dir / "checkpoints"
        ck.mkdir(exist_ok=True)
        n = model.num_timesteps
        model.save(ck / f"step_{n}.zip")
        write_json(
            ck / f"step_{n}.json",
            {
                "steps": n,
                "curriculum": tracker.state.to_dict(),
                "rng": _rng_state(wrappers),
                "wall_s": wall_offset + time.perf_counter() - t_start,
                **({} if gail_wrapper is None else {"gail_rms": rms_state(gail_wrapper)}),
            },
        )

    cur_cb = CurriculumCallback(tracker, echo=echo)
    cbs: list[Any] = [
        cur_cb,
        ProgressCallback(run_dir, cur_cb, cfg.steps, progress_bar=progress_bar, wall_offset=wall_offset),
        CheckpointCallback(cfg.checkpoint_every, save_checkpoint),
    ]
    if cfg.eval_every > 0:
        cbs.append(
            EvalCallback(
                run_dir,
                cfg.vehicle,
                cfg.eval_every,
                cfg.eval_episodes,
                cfg.eval_difficulty,
                cfg.eval_seed,
                obs_options=cfg.obs_options(),
                time_limit_s=cfg.eval_time_limit_s,
            )
        )
    if gail_wrapper is not None:
        from demo_rl.finetune.gail_reward import GAILRewardCallback

        cbs.append(GAILRewardCallback(gail_wrapper, cfg.gail_reward))
    clock = None
    if max_minutes is not None:
        clock = WallClockCallback(60.0 * max_minutes, wall_offset)
        cbs.append(clock)
    callbacks = CallbackList(cbs)
    remaining = cfg.steps - model.num_timesteps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            reset_num_timesteps=reset,
            tb_log_name="ppo",
            progress_bar=False,
        )
    if clock is not None and clock.stopped:
        echo(f"stopped at the {max_minutes:g}-minute limit after {model.num_timesteps} steps")
    save_checkpoint()
    final = run_dir / "model.zip"
    model.save(final)
    write_json(run_dir / "curriculum_history.json", tracker.state.history)
    try:
        from demo_rl.finetune.curve import plot_progress

        plot_progress(run_dir / "progress.csv", run_dir / "curve.png")
    except Exception as exc:  # a missing plot must not lose a trained model
        echo(f"warning: could not draw the training curve ({exc})")
    train_env.close()
    return final


__all__ = ["finetune"]
