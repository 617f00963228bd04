"""``pretrain()``: a registered method (:mod:`demo_rl.pretrain.methods`: BC, GAIL or BC+GAIL from demo files,
DAgger with an expert, HG-DAgger on a person's corrections) into a run folder, validated on the validation maps
beside its ``--init`` policy if it has one.

Run folder::

    RUN_DIR/policy.zip     the pretrained policy: a model zip with its card (finetune --init, evaluate --agent)
    RUN_DIR/reward_net.pt  GAIL's discriminator reward net (gail methods; for fine-tuning with a GAIL reward)
    RUN_DIR/dagger_data.npz  DAgger's aggregated data: ``obs`` and the expert's ``acts`` (dagger; after every round)
    RUN_DIR/hg_dagger_data.npz  HG-DAgger's labels: the person's corrections (and original demos), ``obs`` and ``acts``
    RUN_DIR/rounds/round_R.zip  the policy after DAgger round R, learned std kept (policy.zip: the best round)
    RUN_DIR/config.json    the resolved PretrainConfig
    RUN_DIR/meta.json      the method (from the registry), seeds, demo file hashes, versions, the method's own entries
    RUN_DIR/metrics.json   the method's sections (BC losses, GAIL rounds, DAgger rounds, ...), the validation maps
                           (and the --init policy's, and how the result compares with it)
    RUN_DIR/tb/            TensorBoard logs (imitation's logger)
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.config import to_dict
from demo_rl.envs.config import ObservationConfig
from demo_rl.errors import ConfigError
from demo_rl.pretrain.base import InitPolicy, Prepared, PretrainMethod, RunContext, make_model, save_policy
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.pretrain.methods import get_method, methods_with
from demo_rl.runinfo import run_metadata, write_json

SLOWER_MARGIN = 0.05
"""The result counts as slower than its ``--init`` policy when its total time on the validation maps both
finished exceeds the init's by more than this share (5 %): a smaller difference is within what a retrained
policy's timing varies by."""


def evaluate_on_maps(
    model: Any, vehicle: str, maps: Sequence[str], seed: int = 0, observation: ObservationConfig | None = None
) -> dict[str, Any]:
    """Deterministic rollouts of ``model`` on named maps, in one batch: success, time (150 if not finished),
    collisions."""
    from demo_rl.agents.batched import ModelBatch
    from demo_rl.agents.evaluator import run_spec
    from demo_rl.agents.spec import EvaluationSpec

    rows: list[dict[str, Any]] = []
    if maps:
        spec = EvaluationSpec(maps=tuple(maps), seed=seed)
        for ep in run_spec(spec, vehicle, ModelBatch(model), observation=observation or ObservationConfig()):
            info = ep.rollout.info
            rows.append(
                {
                    "map": spec.maps[ep.task.map_index],
                    "success": bool(info["success"]),
                    "time_s": float(info["time_s"]) if info["success"] else spec.time_limit_s,
                    "collisions": int(info["collisions"]),
                    "checkpoints_passed": int(info["checkpoints_passed"]),
                    "checkpoints_total": int(info["checkpoints_total"]),
                }
            )
            ep.close()
    return {"episodes": rows, "success_rate": float(np.mean([r["success"] for r in rows])) if rows else 0.0}


def validate(model: Any, cfg: PretrainConfig, observation: ObservationConfig) -> dict[str, Any]:
    """The validation maps' rollouts of ``model`` (the one place pretraining validates a policy)."""
    return evaluate_on_maps(model, cfg.vehicle, cfg.eval_maps, seed=cfg.seed, observation=observation)


def compare_with_init(result: dict[str, Any], init: dict[str, Any]) -> dict[str, Any]:
    """How the result did against its ``--init`` policy on the same maps: maps finished by each, the time ratio
    on the maps both finished, and whether it regressed (fewer maps finished, or more than
    :data:`SLOWER_MARGIN` slower on the maps both finished), with the reason."""
    pairs = list(zip(result["episodes"], init["episodes"], strict=True))
    finished = sum(r["success"] for r, _ in pairs), sum(i["success"] for _, i in pairs)
    both = [(r["time_s"], i["time_s"]) for r, i in pairs if r["success"] and i["success"]]
    ratio = sum(t for t, _ in both) / sum(t for _, t in both) if both else None
    reason = None
    if finished[0] < finished[1]:
        reason = f"it finishes {finished[0]} of {len(pairs)} validation maps, the --init policy {finished[1]}"
    elif ratio is not None and ratio > 1.0 + SLOWER_MARGIN:
        reason = (
            f"it is {ratio:.2f}× the --init policy's time on the {len(both)} validation maps both finish "
            f"(more than {1 + SLOWER_MARGIN:.2f}×)"
        )
    return {
        "maps_finished": {"result": finished[0], "init": finished[1]},
        "time_ratio_both_finished": ratio,
        "maps_both_finished": len(both),
        "slower_margin": SLOWER_MARGIN,
        "regressed": reason is not None,
        "reason": reason,
    }


def _cell(row: dict[str, Any]) -> str:
    return f"{row['time_s']:.1f} s" if row["success"] else "DNF"


def report_validation(metrics: dict[str, Any], init: InitPolicy | None, echo: Callable[[str], None]) -> None:
    """Print the validation maps (beside the ``--init`` policy's) and a one-line warning on a regression."""
    v = metrics["validation_maps"]
    if init is None:
        echo("validation maps: " + ", ".join(f"{r['map']} {_cell(r)}" for r in v["episodes"]))
        return
    pairs = zip(v["episodes"], metrics["init_validation_maps"]["episodes"], strict=True)
    echo(
        "validation maps (this policy | --init): " + ", ".join(f"{r['map']} {_cell(r)} | {_cell(i)}" for r, i in pairs)
    )
    against = metrics["against_init"]
    if against["regressed"]:
        echo(
            f"warning: the trained policy is worse than --init {init.spec} on the validation maps: "
            f"{against['reason']} (metrics.json: validation_maps, init_validation_maps)"
        )


def check_out(run_dir: Path, cfg: PretrainConfig | None) -> None:
    """Refuse a run folder that holds a policy, or that is not empty and holds no pretraining run of ``cfg``
    (a folder left by an interrupted run of the same config is written over; None: only the policy check)."""
    if (run_dir / "policy.zip").exists():
        raise ConfigError(f"{run_dir} already holds a pretrained policy; choose another --out")
    if cfg is None or not run_dir.is_dir() or not any(run_dir.iterdir()):
        return
    config = run_dir / "config.json"
    try:
        same = json.loads(config.read_text(encoding="utf-8")) == json.loads(json.dumps(to_dict(cfg)))
    except (OSError, ValueError):
        same = False
    if not same:
        raise ConfigError(f"{run_dir} is not empty and holds no pretraining run of this config; choose another --out")


def _train(
    method: PretrainMethod, prep: Prepared, run_dir: Path, rng: np.random.Generator, *, progress_bar: bool, echo: Any
) -> tuple[Any, dict[str, Any]]:
    """Build the model and train it by ``method``; returns the model and the method's metrics sections."""
    import torch as th
    from imitation.util import logger as imit_logger
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.registration import env_class

    cfg = prep.cfg
    th.set_num_threads(cfg.ppo.torch_threads)
    th.manual_seed(cfg.seed)
    logger = imit_logger.configure(str(run_dir / "tb"), ["tensorboard", "csv"])
    cls = env_class(cfg.vehicle)

    def make() -> Any:
        return Monitor(cls(map=None, difficulty=cfg.gail.difficulty, observation=cfg.observation))

    venv = DummyVecEnv([make] * (cfg.ppo.n_envs if method.rolls_out else 1))
    venv.seed(cfg.seed)
    try:
        model = make_model(cfg, venv, method.rolls_out)
        ctx = RunContext(cfg=cfg, run_dir=run_dir, rng=rng, logger=logger, echo=echo, progress_bar=progress_bar)
        return model, method.train(model, venv, prep, ctx)
    finally:
        venv.close()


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
    """Pretrain a policy by ``cfg.method`` (a registered :class:`~demo_rl.pretrain.base.PretrainMethod`) from
    ``demo_paths``; returns the path of ``policy.zip``.

    DAgger needs no demos (its expert drives and labels); demo files given to it join its data from round 0.
    HG-DAgger trains ``cfg.hg_dagger.init`` on the interventions of the assisted ``demo_paths``, with
    ``original_demos`` (only for it) if given. ``max_episodes`` keeps only the first N episodes of the
    (concatenated) demo files, for data-size ablations. A method with an ``--init`` policy has it validated on
    the same maps, and a result that got worse says so (:func:`compare_with_init`).
    """
    method = get_method(cfg.method)
    run_dir = Path(out)
    check_out(run_dir, None)
    if original_demos and "original_demos" not in method.options:
        raise ConfigError(
            f"--original-demos are the demos {' or '.join(methods_with('original_demos'))} adds to the corrections"
        )
    rng = np.random.default_rng(cfg.seed)
    prep = method.prepare(cfg, demo_paths, rng, echo=echo, max_episodes=max_episodes, original_demos=original_demos)
    check_out(run_dir, prep.cfg)
    # The folder is made once the inputs are known to be enough, so that a refused run leaves none.
    run_dir.mkdir(parents=True, exist_ok=True)
    write_json(run_dir / "config.json", to_dict(prep.cfg))
    meta = run_metadata(seed=cfg.seed, method=method.name, method_summary=method.summary, **prep.meta)
    write_json(run_dir / "meta.json", meta)
    model, sections = _train(method, prep, run_dir, rng, progress_bar=progress_bar, echo=echo)
    policy_path = run_dir / "policy.zip"
    save_policy(model, prep.cfg, policy_path)
    metrics: dict[str, Any] = {"method": method.name, **sections}
    metrics["validation_maps"] = validate(model, prep.cfg, prep.cfg.observation)
    if prep.init is not None and prep.cfg.eval_maps:
        init_obs = prep.init.loaded.card.observation
        metrics["init_validation_maps"] = validate(prep.init.loaded, prep.cfg, init_obs)
        metrics["against_init"] = compare_with_init(metrics["validation_maps"], metrics["init_validation_maps"])
    write_json(run_dir / "metrics.json", metrics)
    report_validation(metrics, prep.init if "against_init" in metrics else None, echo)
    return policy_path
