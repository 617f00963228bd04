"""The ``--init`` policy of a fine-tuning run: read, its card checked against the run's config, and copied in.

:func:`read_init` reads and checks it (refusing ensembles, models that do not fit, and a residual under
``residual.base: init``); :func:`start_from_init` starts a built model from it (its weights, or for a residual over
it, its actor as the frozen base); :func:`load_weights` is the one shape-checked state-dict copy, which resume
uses too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from demo_rl.errors import ModelError
from demo_rl.finetune.config import FinetuneConfig
from demo_rl.policies.card import check_card_fits
from demo_rl.policies.loader import LoadedPolicy, load_policy
from demo_rl.policies.residual import describe_residual


def read_init(path: Path, cfg: FinetuneConfig) -> LoadedPolicy:
    """The ``--init`` policy at ``path``, its card checked against ``cfg`` (vehicle, observation, residual setting,
    action head; a residual over it, ``residual.base: init``, needs an ordinary policy).

    Raises:
        ModelError: an ensemble, a model that does not fit, or a residual under ``residual.base: init``.
    """
    from demo_rl.policies.ensemble import is_ensemble_file

    if is_ensemble_file(path):
        raise ModelError(
            f"{path}: an ensemble of policies cannot be fine-tuned; distil it first (pretrain --method dagger "
            "--expert ENSEMBLE.zip) or pass one of its members as --init"
        )
    src = load_policy(path, str(path))
    over_init = cfg.residual.base == "init"
    if over_init and src.card.residual.enabled:
        raise ModelError(
            f"{path}: is {describe_residual(src.card.residual)}; residual.base: init corrects an ordinary policy "
            "(pass the policy it started from, or extend its own run with finetune --resume --steps N)"
        )
    check_card_fits(
        src.card,
        str(path),
        vehicle=cfg.vehicle,
        observation=cfg.observation,
        residual=None if over_init else cfg.residual,
        action_head=cfg.ppo.action_head,
    )
    return src


def start_from_init(model: Any, src: LoadedPolicy) -> None:
    """Start ``model`` from the checked ``--init`` policy ``src``: its weights, or, for a residual over it, its
    actor as the frozen base, its std and (when the shapes fit) its critic
    (:func:`~demo_rl.policies.frozen_base.start_from`)."""
    from demo_rl.policies.frozen_base import is_residual_over_base, start_from

    if is_residual_over_base(model.policy):
        start_from(model.policy, src.policy, src.source)
    else:
        load_weights(model, src.policy.state_dict(), src.source)


def load_weights(model: Any, theirs: dict[str, Any], where: str) -> None:
    """Load a state dict into ``model.policy`` after checking every parameter's shape."""
    mine = model.policy.state_dict()
    for k, v in mine.items():
        if k not in theirs or tuple(theirs[k].shape) != tuple(v.shape):
            got = tuple(theirs[k].shape) if k in theirs else "missing"
            raise ModelError(f"{where}: parameter {k} is {got}, expected {tuple(v.shape)} (net_arch differs)")
    model.policy.load_state_dict(theirs)


__all__ = ["load_weights", "read_init", "start_from_init"]
