"""``hg-dagger``: the ``--init`` policy trained on a person's corrections (``record --assist`` files).

The labels (:func:`~demo_rl.pretrain.hg_dagger.load_corrections`) are the person's applied actions where they
had the wheel, plus the original demos if given; the ``--init`` policy (its card and weights, never unpickled) is
rebuilt as the PPO model pretraining builds, trained with the BC loss on them
(:func:`~demo_rl.pretrain.dagger.fit_epochs`) and keeps its exploration std, so the loop is watch → take over
where it fails → retrain → watch. Like every method with an ``--init``, the result is validated beside it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.pretrain.base import Prepared, PretrainMethod, RunContext, load_init
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.pretrain.hg_dagger import DATA_NAME, load_corrections
from demo_rl.runinfo import file_sha256


def _mse(policy: Any, obs: np.ndarray, acts: np.ndarray) -> float | None:
    import torch as th

    from demo_rl.pretrain.bc import evaluate_clone

    if not len(obs):
        return None
    return evaluate_clone(policy, th.as_tensor(obs), th.as_tensor(acts))["action_mse"]


def _actions(policy: Any, obs: np.ndarray) -> np.ndarray:
    import torch as th

    with th.no_grad():
        return np.asarray(policy.get_distribution(th.as_tensor(obs)).mode().clamp(-1, 1).numpy())


class HGDAgger(PretrainMethod):
    """HG-DAgger on the interventions of assisted demo files."""

    name = "hg-dagger"
    summary = "HG-DAgger: the --init policy trained on a person's corrections (record --assist)"
    section = "hg_dagger"
    options = frozenset({"init", "original_demos"})

    def prepare(
        self,
        cfg: PretrainConfig,
        demo_paths: Sequence[str | Path],
        rng: np.random.Generator,
        *,
        echo: Callable[[str], None],
        max_episodes: int | None = None,
        original_demos: Sequence[str | Path] = (),
    ) -> Prepared:
        """The ``--init`` policy and the corrections (and original demos), observed as it observes.

        Raises:
            ConfigError: no ``init``, or a residual init.
            ModelError: an init model that cannot be read or is for another vehicle.
            DemoFileError: a demo file without interventions, or observations that do not fit the policy.
        """
        from demo_rl.pretrain.dataset import load_demo_arrays

        hg = cfg.hg_dagger
        if not hg.init:
            raise ConfigError("hg-dagger needs the policy to correct (--init MODEL)")
        init = load_init(hg.init, cfg.vehicle)
        card = init.loaded.card
        if card.residual.enabled:
            raise ConfigError(f"{init.path}: hg-dagger trains plain policies; a residual model is not supported")
        cfg = dataclasses.replace(cfg, ppo=card.policy, observation=card.observation)
        data = load_corrections(demo_paths, cfg.vehicle, card.observation, hg.keep_handback_wait)
        obs, acts = data.obs, data.acts
        n_original = 0
        if original_demos:
            o, a = load_demo_arrays(original_demos, cfg.vehicle, card.observation)
            obs, acts, n_original = np.concatenate([obs, o]), np.concatenate([acts, a]), len(o)
        if obs.shape[1:] != tuple(init.loaded.observation_space.shape):
            raise DemoFileError(
                f"the demos' observations {obs.shape[1:]} do not fit the policy's {init.loaded.observation_space.shape}"
            )
        meta = {
            "init": {"spec": hg.init, "path": str(init.path), "sha256": file_sha256(init.path)},
            "demo_files": data.files,
            "intervention_steps": sum(f["intervention_steps"] for f in data.files),
            "labelled_steps": len(data.obs),
            "handback_wait": ("kept" if hg.keep_handback_wait else "left out of the labels"),
            "original_demos": [{"path": str(p), "sha256": file_sha256(p)} for p in original_demos],
            "original_steps": n_original,
        }
        prep = Prepared(cfg=cfg, data=data, meta=meta, init=init)
        prep.settings.update(obs=obs, acts=acts, original_steps=n_original)
        return prep

    def train(self, model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
        """BC epochs on the labels from the ``--init`` weights; writes the labels (``hg_dagger_data.npz``)."""
        import torch as th
        from imitation.algorithms.bc import BehaviorCloningLossCalculator

        from demo_rl.pretrain.dagger import fit_epochs

        cfg, data = ctx.cfg, prep.data
        obs, acts = prep.settings["obs"], prep.settings["acts"]
        assert prep.init is not None
        model.policy.load_state_dict(prep.init.loaded.policy.state_dict())
        policy = model.policy
        log_std = policy.log_std.detach().clone()
        before = {"labels": _mse(policy, data.obs, data.acts), "agent_states": _actions(policy, data.agent_obs)}
        loss_fn = BehaviorCloningLossCalculator(ent_weight=cfg.bc.ent_weight, l2_weight=cfg.bc.l2_weight)
        optimiser = th.optim.Adam(policy.parameters(), lr=cfg.bc.learning_rate)
        loss = fit_epochs(policy, optimiser, loss_fn, obs, acts, cfg.hg_dagger.epochs, cfg.bc.batch_size, ctx.rng)
        with th.no_grad():
            policy.log_std.copy_(log_std)  # the init's exploration std: fine-tuning continues from it
        np.savez_compressed(ctx.run_dir / DATA_NAME, obs=obs, acts=acts)
        after_agent = _actions(policy, data.agent_obs)
        drift = float(np.mean((after_agent - before["agent_states"]) ** 2)) if len(after_agent) else None
        mse = {"before": before["labels"], "after": _mse(policy, data.obs, data.acts)}
        n_original = prep.settings["original_steps"]
        ctx.echo(
            f"HG-DAgger: {len(data.obs)} labelled steps of {len(data.files)} file(s)"
            + (f" + {n_original} original demo steps" if n_original else "")
            + f"; action MSE on the corrections {mse['before']:.3f} → {mse['after']:.3f}"
        )
        return {
            "hg_dagger": {
                "epochs": cfg.hg_dagger.epochs,
                "training_steps": len(obs),
                "labelled_steps": len(data.obs),
                "bc_loss": loss,
                "label_action_mse": mse,
                "agent_state_action_change_mse": drift,
            }
        }
