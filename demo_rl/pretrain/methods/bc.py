"""``bc``: behaviour cloning of the demos (imitation's ``bc.BC``, :func:`~demo_rl.pretrain.bc.train_bc`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from demo_rl.pretrain.base import Prepared, PretrainMethod, RunContext
from demo_rl.pretrain.config import BCConfig, PretrainConfig


def fitted_bc_config(cfg: PretrainConfig, prep: Prepared, echo: Callable[[str], None]) -> BCConfig:
    """``cfg.bc`` with a batch that fits the training episodes (refused if too few); says when it shrank."""
    from demo_rl.pretrain.dataset import fit_batch

    n_train = prep.data.n_train
    batch = fit_batch(n_train, cfg.bc.batch_size, "BC")
    bc_cfg = cfg.bc
    if batch != cfg.bc.batch_size:
        echo(
            f"BC: the training episodes hold {n_train} transitions, fewer than bc.batch_size "
            f"{cfg.bc.batch_size}: using {batch}"
        )
        bc_cfg = dataclasses.replace(cfg.bc, batch_size=batch)
    if not prep.data.val_idx:
        echo("BC: only 1 demo episode, none to hold out for validation: early stopping watches the training loss")
    return bc_cfg


def run_bc(model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
    """Clone the training episodes into ``model.policy``; returns ``metrics.json``'s ``bc`` section."""
    from demo_rl.pretrain.bc import train_bc

    bc_cfg: BCConfig = prep.settings["bc"]
    b = train_bc(
        model.policy,
        venv.observation_space,
        venv.action_space,
        prep.data.train,
        prep.data.validation,
        bc_cfg,
        ctx.rng,
        logger=ctx.logger,
        echo=ctx.echo,
        progress_bar=ctx.progress_bar,
    )
    b["batch_size"] = bc_cfg.batch_size
    iv, fv = b["initial"]["validation"], b["trained"]["validation"]
    ctx.echo(
        f"BC: validation NLL {iv['neglogp']:.3f} → {fv['neglogp']:.3f}, action MSE {iv['action_mse']:.3f} → "
        f"{fv['action_mse']:.3f} (best epoch {b['best_epoch']} of {b['epochs_run']}; the learned std "
        f"{', '.join(f'{x:.2f}' for x in b['learned_std'])} is then set to {ctx.cfg.bc.post_bc_std})"
    )
    return b


class BehaviourCloning(PretrainMethod):
    """Behaviour cloning of the demos, early-stopped on held-out episodes."""

    name = "bc"
    summary = "behaviour cloning of the demos"

    def complete(self, prep: Prepared, echo: Callable[[str], None]) -> Prepared:
        """BC's batch fitted to the demos."""
        prep.settings["bc"] = fitted_bc_config(prep.cfg, prep, echo)
        return prep

    def train(self, model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
        """BC on the training episodes."""
        return {"bc": run_bc(model, venv, prep, ctx)}
