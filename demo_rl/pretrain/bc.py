"""Behaviour cloning with imitation's ``bc.BC`` on the PPO policy that fine-tuning will continue.

The hand-off users of imitation and SB3 ask for most (imitation #781/#862, SB3 #543): build the SB3 PPO model
first and give ``model.policy`` to ``bc.BC``, so that the cloned weights live in an SB3 zip that
``PPO.load`` and ``demo-rl finetune --init`` read. Episodes are split into training and validation sets; the
validation negative log-likelihood drives early stopping and the best epoch's weights are kept. Afterwards the
policy's log std is set to ``post_bc_std`` (SB3's default std of 1 on [-1, 1] actions would wreck the clone
under PPO's sampling).
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch as th

from demo_rl.policies.ppo import set_action_std
from demo_rl.pretrain.config import BCConfig


def flatten_trajectories(trajs: Sequence[Any]) -> tuple[th.Tensor, th.Tensor]:
    obs = np.concatenate([t.obs[:-1] for t in trajs]).astype(np.float32)
    acts = np.concatenate([t.acts for t in trajs]).astype(np.float32)
    return th.as_tensor(obs), th.as_tensor(acts)


@th.no_grad()
def evaluate_clone(policy: Any, obs: th.Tensor, acts: th.Tensor) -> dict[str, float]:
    """Negative log-likelihood and the MSE of the deterministic action (the Gaussian's mean, the mixture's most
    probable component's mean) of ``policy`` on (obs, acts)."""
    policy.set_training_mode(False)
    _, log_prob, _ = policy.evaluate_actions(obs, acts)
    action = policy.get_distribution(obs).mode().clamp(-1, 1)
    return {"neglogp": float(-log_prob.mean()), "action_mse": float(((action - acts) ** 2).mean())}


def train_bc(
    policy: Any,
    observation_space: Any,
    action_space: Any,
    train_trajs: Sequence[Any],
    val_trajs: Sequence[Any],
    cfg: BCConfig,
    rng: np.random.Generator,
    logger: Any = None,
    echo: Callable[[str], None] = print,
    progress_bar: bool = True,
) -> dict[str, Any]:
    """Clone the demonstrations into ``policy`` (in place); returns the metrics."""
    from imitation.algorithms import bc

    trainer = bc.BC(
        observation_space=observation_space,
        action_space=action_space,
        rng=rng,
        policy=policy,
        demonstrations=list(train_trajs),
        batch_size=cfg.batch_size,
        optimizer_kwargs={"lr": cfg.learning_rate},
        ent_weight=cfg.ent_weight,
        l2_weight=cfg.l2_weight,
        custom_logger=logger,
    )
    tr_obs, tr_acts = flatten_trajectories(train_trajs)
    val_obs, val_acts = flatten_trajectories(val_trajs) if val_trajs else (tr_obs, tr_acts)
    initial = {
        "train": evaluate_clone(policy, tr_obs, tr_acts),
        "validation": evaluate_clone(policy, val_obs, val_acts),
    }
    history: list[dict[str, Any]] = []
    best = math.inf
    best_state = copy.deepcopy(policy.state_dict())
    best_epoch = 0
    bar: Any = None
    if progress_bar:
        from tqdm.auto import tqdm

        bar = tqdm(total=cfg.epochs, desc="BC epochs", unit="epoch", dynamic_ncols=True)
    for epoch in range(1, cfg.epochs + 1):
        with warnings.catch_warnings():  # imitation 1.0.1 logs its loss tensors with float(tensor)
            warnings.filterwarnings("ignore", message="Converting a tensor with requires_grad=True to a scalar")
            trainer.train(n_epochs=1, progress_bar=False, log_interval=10**9)
        row: dict[str, Any] = {
            "epoch": epoch,
            "train": evaluate_clone(policy, tr_obs, tr_acts),
            "validation": evaluate_clone(policy, val_obs, val_acts),
        }
        history.append(row)
        if logger is not None:
            for split in ("train", "validation"):
                for k, v in row[split].items():
                    logger.record(f"bc_epoch/{split}_{k}", v)
            logger.dump(epoch)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"val nll {row['validation']['neglogp']:.3f}")
        if row["validation"]["neglogp"] < best - 1e-6:
            best, best_epoch = row["validation"]["neglogp"], epoch
            best_state = copy.deepcopy(policy.state_dict())
        elif epoch - best_epoch >= cfg.patience:
            echo(f"BC: early stop at epoch {epoch} (best validation NLL {best:.4f} at epoch {best_epoch})")
            break
    if bar is not None:
        bar.close()
    policy.load_state_dict(best_state)
    learned_std = th.exp(policy.log_std.detach()).flatten().tolist()
    trained = {
        "train": evaluate_clone(policy, tr_obs, tr_acts),
        "validation": evaluate_clone(policy, val_obs, val_acts),
    }
    set_action_std(policy, cfg.post_bc_std)
    final = {"train": evaluate_clone(policy, tr_obs, tr_acts), "validation": evaluate_clone(policy, val_obs, val_acts)}
    return {
        "initial": initial,
        "history": history,
        "best_epoch": best_epoch,
        "epochs_run": len(history),
        "trained": trained,
        "final": final,
        "learned_std": learned_std,
        "post_bc_std": cfg.post_bc_std,
        "train_transitions": len(tr_obs),
        "validation_transitions": len(val_obs) if val_trajs else 0,
    }
