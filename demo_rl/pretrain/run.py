"""``pretrain()``: BC, GAIL or BC+GAIL from demo files, DAgger with an expert, or HG-DAgger on a person's
corrections, into a run folder.

Run folder::

    RUN_DIR/policy.zip     the pretrained policy: a model zip with its card (finetune --init, evaluate --agent)
    RUN_DIR/reward_net.pt  GAIL's discriminator reward net (gail methods; for fine-tuning with a GAIL reward)
    RUN_DIR/dagger_data.npz  DAgger's aggregated data: ``obs`` and the expert's ``acts`` (dagger; after every round)
    RUN_DIR/hg_dagger_data.npz  HG-DAgger's labels: the person's corrections (and original demos), ``obs`` and ``acts``
    RUN_DIR/rounds/round_R.zip  the policy after DAgger round R, learned std kept (policy.zip: the best round)
    RUN_DIR/config.json    the resolved PretrainConfig
    RUN_DIR/meta.json      seeds, demo file hashes, versions, GAIL's horizon treatment, DAgger's model expert
    RUN_DIR/metrics.json   BC losses per epoch, GAIL rounds, the batches used, success on the validation maps
    RUN_DIR/tb/            TensorBoard logs (imitation's logger)
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.config import to_dict
from demo_rl.envs.config import ObservationConfig
from demo_rl.errors import ConfigError
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.runinfo import file_sha256, run_metadata, write_json


def make_model(cfg: PretrainConfig, venv: Any) -> Any:
    """The SB3 PPO model (the architecture fine-tuning continues) whose policy pretraining trains.

    BC and DAgger never fill PPO's rollout buffer, so for them SB3's warning that the mini-batch size does not
    divide ``n_steps * n_envs`` (true of their one-env venv) is silenced. GAIL's generator does roll out, and
    keeps the warning.
    """
    from demo_rl.policies.ppo import make_ppo

    with warnings.catch_warnings():
        if "gail" not in cfg.method:
            warnings.filterwarnings("ignore", message="You have specified a mini-batch size", category=UserWarning)
        return make_ppo(cfg.ppo, venv, cfg.seed)


def save_policy(model: Any, cfg: PretrainConfig, path: Path) -> None:
    """Write ``model``'s policy as a model zip with the card of this pretraining run."""
    from demo_rl.policies.card import ModelCard
    from demo_rl.policies.loader import save_model
    from demo_rl.runinfo import git_sha

    recipe = {"stage": "pretrain", "method": cfg.method, "config": to_dict(cfg), "git_sha": git_sha()}
    save_model(model, path, ModelCard.for_model(model, cfg.vehicle, cfg.observation, cfg.ppo, recipe=recipe))


def _load_model_expert(cfg: PretrainConfig) -> tuple[Path, Any] | None:
    """DAgger's model expert (None for the heuristic): its file and the agent, loaded against the learner's
    observation so that a bad one fails before the run folder exists."""
    if cfg.dagger.expert == "heuristic":
        return None
    from demo_rl.envs.registration import env_class
    from demo_rl.policies.loader import policy_file
    from demo_rl.pretrain.dagger import make_expert

    env = env_class(cfg.vehicle)(map=None, observation=cfg.observation)
    try:
        agent = make_expert(cfg.dagger, cfg.vehicle, env)
    finally:
        env.close()
    return policy_file(cfg.dagger.expert), agent


def evaluate_on_maps(
    model: Any, vehicle: str, maps: Sequence[str], seed: int = 0, observation: ObservationConfig | None = None
) -> dict[str, Any]:
    """Deterministic rollouts of ``model`` on named maps: success, time (150 if not finished), collisions."""
    from demo_rl.envs.registration import env_class
    from demo_rl.envs.rollout import run_episode
    from demo_rl.evaluate.agents import ModelAgent

    cls = env_class(vehicle)
    rows: list[dict[str, Any]] = []
    for name in maps:
        info = run_episode(ModelAgent(model), cls(map=name, observation=observation or ObservationConfig()), seed).info
        rows.append(
            {
                "map": name,
                "success": bool(info["success"]),
                "time_s": float(info["time_s"]) if info["success"] else 150.0,
                "collisions": int(info["collisions"]),
                "checkpoints_passed": int(info["checkpoints_passed"]),
                "checkpoints_total": int(info["checkpoints_total"]),
            }
        )
    return {"episodes": rows, "success_rate": float(np.mean([r["success"] for r in rows])) if rows else 0.0}


def pretrain(
    cfg: PretrainConfig,
    demo_paths: Sequence[str | Path],
    out: str | Path,
    *,
    progress_bar: bool = True,
    echo: Callable[[str], None] = print,
    max_episodes: int | None = None,
    original_demos: Sequence[str | Path] = (),
) -> Path:
    """Pretrain a policy from ``demo_paths``; returns the path of ``policy.zip``.

    DAgger needs no demos (its expert drives and labels); demo files given to it join its data from round 0.
    HG-DAgger (:mod:`demo_rl.pretrain.hg_dagger`) trains ``cfg.hg_dagger.init`` on the interventions of the
    assisted ``demo_paths``, with ``original_demos`` (only for it) if given.

    ``max_episodes`` keeps only the first N episodes of the (concatenated) demo files, for data-size ablations.
    """
    import torch as th
    from imitation.util import logger as imit_logger
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.registration import env_class
    from demo_rl.pretrain.bc import train_bc
    from demo_rl.pretrain.dataset import fit_batch, load_checked, split_episodes, with_clock, without_lidar
    from demo_rl.pretrain.gail import build_gail, train_gail

    if cfg.method == "hg-dagger":
        from demo_rl.pretrain.hg_dagger import pretrain_hg_dagger

        return pretrain_hg_dagger(cfg, demo_paths, out, original_demos=original_demos, echo=echo)
    if original_demos:
        raise ConfigError("--original-demos are the demos HG-DAgger adds to the corrections (--method hg-dagger)")
    run_dir = Path(out)
    if (run_dir / "policy.zip").exists():
        raise ConfigError(f"{run_dir} already holds a pretrained policy; choose another --out")
    if not demo_paths and cfg.method != "dagger":
        raise ConfigError(f"--method {cfg.method} needs demo files (--demos)")
    trajs: list[Any] = []
    if demo_paths:
        demos = load_checked(demo_paths, cfg.vehicle)
        trajs = demos.to_trajectories()
        if max_episodes is not None:
            if max_episodes < 1:
                raise ConfigError(f"max_episodes must be at least 1, got {max_episodes}")
            trajs = trajs[:max_episodes]
        used = demos.episodes[: len(trajs)]
        failed = sum(not ep.success for ep in used)
        if failed:
            echo(
                f"warning: {failed} of {len(used)} demo episodes did not reach the goal (success false); "
                f"{cfg.method} imitates them as well (drop them from the demo files to train on finished ones)"
            )
        layout = demos.metadata.observation_layout
        if not cfg.observation.lidar:
            trajs = [without_lidar(t, layout) for t in trajs]
        trajs = [with_clock(t, layout, cfg.observation) for t in trajs]
    model_expert = _load_model_expert(cfg) if cfg.method == "dagger" else None
    th.set_num_threads(cfg.ppo.torch_threads)
    th.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    train_idx, val_idx = split_episodes(len(trajs), cfg.bc.validation_fraction, rng)
    train_trajs = [trajs[i] for i in train_idx]
    val_trajs = [trajs[i] for i in val_idx]
    n_train = sum(len(t.acts) for t in train_trajs)
    bc_cfg = cfg.bc
    if cfg.method in ("bc", "bc+gail"):
        batch = fit_batch(n_train, cfg.bc.batch_size, "BC")
        if batch != cfg.bc.batch_size:
            echo(
                f"BC: the training episodes hold {n_train} transitions, fewer than bc.batch_size "
                f"{cfg.bc.batch_size}: using {batch}"
            )
            bc_cfg = dataclasses.replace(cfg.bc, batch_size=batch)
        if not val_trajs:
            echo("BC: only 1 demo episode, none to hold out for validation: early stopping watches the training loss")
    if "gail" in cfg.method:  # refused before the run folder exists; build_gail fits the batch and says so
        fit_batch(n_train, cfg.gail.demo_batch_size, "GAIL")
    # The folder is made once the demos are known to be enough, so that a refused run leaves none.
    run_dir.mkdir(parents=True, exist_ok=True)
    write_json(run_dir / "config.json", to_dict(cfg))
    meta = run_metadata(
        seed=cfg.seed,
        method=cfg.method,
        demo_files=[{"path": str(p), "sha256": file_sha256(p)} for p in demo_paths],
        episodes={"train": train_idx, "validation": val_idx, "used": len(trajs)},
        gail_horizon=("variable (allow_variable_horizon=True)" if cfg.gail.allow_variable_horizon else "fixed")
        if "gail" in cfg.method
        else None,
        gail_reward=cfg.gail.reward if "gail" in cfg.method else None,
        dagger_expert=None
        if model_expert is None
        else {"spec": cfg.dagger.expert, "path": str(model_expert[0]), "sha256": file_sha256(model_expert[0])},
    )
    write_json(run_dir / "meta.json", meta)
    logger = imit_logger.configure(str(run_dir / "tb"), ["tensorboard", "csv"])

    cls = env_class(cfg.vehicle)
    n_envs = cfg.ppo.n_envs if "gail" in cfg.method else 1

    def make(i: int) -> Callable[[], Any]:
        return lambda: Monitor(cls(map=None, difficulty=cfg.gail.difficulty, observation=cfg.observation))

    venv = DummyVecEnv([make(i) for i in range(n_envs)])
    venv.seed(cfg.seed)
    model = make_model(cfg, venv)
    metrics: dict[str, Any] = {"method": cfg.method}
    if cfg.method in ("bc", "bc+gail"):
        metrics["bc"] = train_bc(
            model.policy,
            venv.observation_space,
            venv.action_space,
            train_trajs,
            val_trajs,
            bc_cfg,
            rng,
            logger=logger,
            echo=echo,
            progress_bar=progress_bar,
        )
        b = metrics["bc"]
        b["batch_size"] = bc_cfg.batch_size
        iv, fv = b["initial"]["validation"], b["trained"]["validation"]
        echo(
            f"BC: validation NLL {iv['neglogp']:.3f} → {fv['neglogp']:.3f}, action MSE {iv['action_mse']:.3f} → "
            f"{fv['action_mse']:.3f} (best epoch {b['best_epoch']} of {b['epochs_run']}; the learned std "
            f"{', '.join(f'{x:.2f}' for x in b['learned_std'])} is then set to {cfg.bc.post_bc_std})"
        )
    if cfg.method == "dagger":
        from demo_rl.pretrain.bc import flatten_trajectories
        from demo_rl.pretrain.dagger import train_dagger

        (run_dir / "rounds").mkdir(exist_ok=True)

        def keep_round(r: int, obs: np.ndarray, acts: np.ndarray) -> None:
            np.savez_compressed(run_dir / "dagger_data.npz", obs=obs, acts=acts)
            save_policy(model, cfg, run_dir / "rounds" / f"round_{r}.zip")

        seed_data = None
        if trajs:
            o, a = flatten_trajectories(trajs)
            seed_data = (o.numpy(), a.numpy())
        metrics["dagger"] = train_dagger(
            model.policy,
            cfg.vehicle,
            cfg.dagger,
            cfg.bc,
            rng,
            observation=cfg.observation,
            seed_data=seed_data,
            logger=logger,
            echo=echo,
            progress_bar=progress_bar,
            on_round=keep_round,
            expert=None if model_expert is None else model_expert[1],
        )
    if cfg.method in ("gail", "bc+gail"):
        trainer = build_gail(model, venv, train_trajs, cfg.gail, logger=logger, echo=echo)
        metrics["gail"] = {
            "demo_transitions": n_train,
            "demo_batch_size": int(trainer.demo_batch_size),
            "demo_batch_size_configured": cfg.gail.demo_batch_size,
            **train_gail(trainer, cfg.gail.total_timesteps, echo=echo, progress_bar=progress_bar),
        }
        from demo_rl.pretrain.gail import save_reward_net

        save_reward_net(trainer.reward_train, run_dir / "reward_net.pt")
    policy_path = run_dir / "policy.zip"
    save_policy(model, cfg, policy_path)
    metrics["validation_maps"] = evaluate_on_maps(
        model, cfg.vehicle, cfg.eval_maps, seed=cfg.seed, observation=cfg.observation
    )
    write_json(run_dir / "metrics.json", metrics)
    v = metrics["validation_maps"]
    echo(
        "validation maps: "
        + ", ".join(f"{r['map']} {format(r['time_s'], '.1f') + ' s' if r['success'] else 'DNF'}" for r in v["episodes"])
    )
    venv.close()
    return policy_path
