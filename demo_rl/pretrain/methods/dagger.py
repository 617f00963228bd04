"""``dagger``: an expert (the heuristic driver, or a trained agent to distil) labels every state the learner
visits (:func:`~demo_rl.pretrain.dagger.train_dagger`); demo files, if given, join its data from round 0."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.pretrain.base import Prepared, PretrainMethod, RunContext, save_policy
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.runinfo import file_sha256


def load_model_expert(cfg: PretrainConfig) -> tuple[Path, Any] | None:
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


class DAgger(PretrainMethod):
    """DAgger with a scripted or trained expert; keeps the best round (``RUN_DIR/rounds/``, ``dagger_data.npz``)."""

    name = "dagger"
    summary = "DAgger: an expert labels the states the learner visits"
    needs_demos = False
    section = "dagger"
    options = frozenset({"expert"})

    def complete(self, prep: Prepared, echo: Callable[[str], None]) -> Prepared:
        """The model expert, loaded and checked."""
        cfg = prep.cfg
        expert = load_model_expert(cfg)
        prep.settings["expert"] = None if expert is None else expert[1]
        prep.meta["dagger_expert"] = (
            None
            if expert is None
            else {"spec": cfg.dagger.expert, "path": str(expert[0]), "sha256": file_sha256(expert[0])}
        )
        return prep

    def train(self, model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
        """The DAgger rounds; the data and each round's policy are kept as they go."""
        from demo_rl.pretrain.bc import flatten_trajectories
        from demo_rl.pretrain.dagger import train_dagger

        cfg, run_dir = ctx.cfg, ctx.run_dir
        (run_dir / "rounds").mkdir(exist_ok=True)

        def keep_round(r: int, obs: np.ndarray, acts: np.ndarray) -> None:
            np.savez_compressed(run_dir / "dagger_data.npz", obs=obs, acts=acts)
            save_policy(model, cfg, run_dir / "rounds" / f"round_{r}.zip")

        seed_data = None
        if prep.data.trajs:
            o, a = flatten_trajectories(prep.data.trajs)
            seed_data = (o.numpy(), a.numpy())
        dagger = train_dagger(
            model.policy,
            cfg.vehicle,
            cfg.dagger,
            cfg.bc,
            ctx.rng,
            observation=cfg.observation,
            seed_data=seed_data,
            logger=ctx.logger,
            echo=ctx.echo,
            progress_bar=ctx.progress_bar,
            on_round=keep_round,
            expert=prep.settings["expert"],
        )
        return {"dagger": dagger}
