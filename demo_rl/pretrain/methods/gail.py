"""``gail`` and ``bc+gail``: GAIL (imitation's ``GAIL``) with a PPO generator of the fine-tuning architecture,
from scratch or from a BC warm start. The discriminator is saved as ``RUN_DIR/reward_net.pt``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from demo_rl.pretrain.base import Prepared, PretrainMethod, RunContext
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.pretrain.methods.bc import fitted_bc_config, run_bc


def gail_meta(cfg: PretrainConfig) -> dict[str, Any]:
    """``meta.json``'s GAIL entries: the horizon treatment and the reward mode."""
    return {"gail_horizon": "variable (allow_variable_horizon=True)", "gail_reward": cfg.gail.reward}


def check_gail_batch(cfg: PretrainConfig, prep: Prepared) -> None:
    """Refuse demos too short for a discriminator batch before the run folder exists (``build_gail`` later fits
    the batch and says so); add GAIL's ``meta.json`` entries."""
    from demo_rl.pretrain.dataset import fit_batch

    fit_batch(prep.data.n_train, cfg.gail.demo_batch_size, "GAIL")
    prep.meta.update(gail_meta(cfg))


def run_gail(model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
    """GAIL rounds on the training episodes; writes ``reward_net.pt``; returns ``metrics.json``'s ``gail``."""
    from demo_rl.pretrain.gail import build_gail, save_reward_net, train_gail

    cfg = ctx.cfg
    trainer = build_gail(model, venv, prep.data.train, cfg.gail, logger=ctx.logger, echo=ctx.echo)
    out = {
        "demo_transitions": prep.data.n_train,
        "demo_batch_size": int(trainer.demo_batch_size),
        "demo_batch_size_configured": cfg.gail.demo_batch_size,
        **train_gail(trainer, cfg.gail.total_timesteps, echo=ctx.echo, progress_bar=ctx.progress_bar),
    }
    save_reward_net(trainer.reward_train, ctx.run_dir / "reward_net.pt")
    return out


class GAIL(PretrainMethod):
    """GAIL from a fresh policy."""

    name = "gail"
    summary = "GAIL (a discriminator's reward, a PPO generator)"
    rolls_out = True

    def complete(self, prep: Prepared, echo: Callable[[str], None]) -> Prepared:
        """The demos checked to hold a discriminator batch."""
        check_gail_batch(prep.cfg, prep)
        return prep

    def train(self, model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
        """GAIL rounds."""
        return {"gail": run_gail(model, venv, prep, ctx)}


class BCThenGAIL(GAIL):
    """BC warm start, then GAIL."""

    name = "bc+gail"
    summary = "behaviour cloning, then GAIL from the clone"

    def complete(self, prep: Prepared, echo: Callable[[str], None]) -> Prepared:
        """BC's fitted batch and GAIL's check."""
        prep.settings["bc"] = fitted_bc_config(prep.cfg, prep, echo)
        check_gail_batch(prep.cfg, prep)
        return prep

    def train(self, model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
        """BC, then GAIL rounds from the clone."""
        return {"bc": run_bc(model, venv, prep, ctx), "gail": run_gail(model, venv, prep, ctx)}
