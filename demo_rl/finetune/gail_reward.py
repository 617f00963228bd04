"""A GAIL reward kept during fine-tuning: env reward + a fading weight × the normalised discriminator reward.

The discriminator is the frozen ``reward_net.pt`` of a GAIL pretraining run. The wrapper is the one GAIL's
``mixed`` mode trains with (:class:`~demo_rl.pretrain.gail.MixedRewardVecEnvWrapper`), so the mix PPO sees
here is the mix the generator saw while pretraining. :class:`GAILRewardCallback` sets the weight from
``model.num_timesteps`` at every rollout, so a resumed run continues the fade where it stopped; the running
normalisation is saved in the checkpoints (:func:`rms_state` / :func:`restore_rms`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from demo_rl.errors import ConfigError
from demo_rl.finetune.config import GAILRewardConfig
from demo_rl.pretrain.gail import MixedRewardVecEnvWrapper, load_reward_net_file

REWARD_NET_FILE = "reward_net.pt"


def find_reward_net(cfg: GAILRewardConfig, init_path: Path | None) -> Path:
    """The reward net to use: ``cfg.reward_net``, else the one beside the ``--init`` policy."""
    if cfg.reward_net is not None:
        p = Path(cfg.reward_net)
        if not p.is_file():
            raise ConfigError(f"gail_reward.reward_net: {p} is not a file")
        return p
    if init_path is None:
        raise ConfigError("gail_reward.strength > 0 needs a GAIL reward net: set gail_reward.reward_net or --init")
    p = init_path.parent / REWARD_NET_FILE
    if not p.is_file():
        raise ConfigError(
            f"gail_reward.strength > 0 but {init_path.parent} has no {REWARD_NET_FILE} "
            "(pretrain with --method gail or bc+gail, or set gail_reward.reward_net)"
        )
    return p


def load_reward_net(path: Path, observation_space: Any, action_space: Any) -> Any:
    """The reward net saved by GAIL pretraining, checked against the env's spaces, frozen, on the CPU (loaded as
    weights only: :func:`demo_rl.pretrain.gail.load_reward_net_file`)."""
    net = load_reward_net_file(path, observation_space, action_space)
    net.eval()
    for p in net.parameters():
        p.requires_grad_(False)
    return net


def wrap_with_gail_reward(venv: Any, reward_net: Any, strength: float) -> MixedRewardVecEnvWrapper:
    """``venv`` whose rewards are env reward + ``strength`` × the normalised reward of ``reward_net``."""
    return MixedRewardVecEnvWrapper(venv, reward_net.predict_processed, strength)


def faded_strength(cfg: GAILRewardConfig, step: int) -> float:
    """The weight at env step ``step``: linear from ``cfg.strength`` to 0 over ``cfg.fade_steps`` (0: never fades,
    :func:`~demo_rl.finetune.config.fade_weight`)."""
    from demo_rl.finetune.config import fade_weight

    return cfg.strength * fade_weight(cfg.fade_steps, step)


def rms_state(wrapper: MixedRewardVecEnvWrapper) -> dict[str, float]:
    """The running normalisation, for a checkpoint."""
    return {"mean": float(wrapper.rms.mean), "var": float(wrapper.rms.var), "count": float(wrapper.rms.count)}


def restore_rms(wrapper: MixedRewardVecEnvWrapper, state: dict[str, float]) -> None:
    """Restore what :func:`rms_state` saved."""
    wrapper.rms.mean = np.asarray(state["mean"], dtype=np.float64)
    wrapper.rms.var = np.asarray(state["var"], dtype=np.float64)
    wrapper.rms.count = float(state["count"])


class GAILRewardCallback(BaseCallback):
    """Sets the wrapper's weight from the step count before every rollout and logs it."""

    def __init__(self, wrapper: MixedRewardVecEnvWrapper, cfg: GAILRewardConfig) -> None:
        super().__init__()
        self.wrapper = wrapper
        self.cfg = cfg

    def _on_training_start(self) -> None:
        self.wrapper.strength = faded_strength(self.cfg, self.num_timesteps)

    def _on_rollout_start(self) -> None:
        self.wrapper.strength = faded_strength(self.cfg, self.num_timesteps)
        self.logger.record("train/gail_strength", self.wrapper.strength)

    def _on_step(self) -> bool:
        return True
