"""The shared actor-critic: PPO hyperparameters and the one constructor of PPO models.

Pretraining (BC's policy, GAIL's generator), fine-tuning and the training benchmark all build their SB3 PPO
models here, so a pretrained policy always has the architecture fine-tuning continues.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from demo_rl.errors import ConfigError


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters. The defaults are the fast configuration measured by ``demo-rl bench train``."""

    n_envs: int = 16
    """Environments stepped together in one process (DummyVecEnv)."""
    n_steps: int = 128
    """Steps per env per rollout (rollout size = n_envs × n_steps = 2048, SB3's default rollout)."""
    batch_size: int = 256
    """Minibatch size of the gradient steps (80 per rollout, SB3's defaults take 320 of 64). With the fine-tuning
    envs' shaping and stall limit, batch 256 and 128 learnt alike (held-out success after 200k steps at
    difficulty 0.1, seeds 0–2: 0.90/0.93/0.97 and 1.00/0.93/1.00) and 256 trained 1.3× faster; without the stall
    limit both often learnt to stand still. 1024 × 5 epochs was 6× SB3's speed but learnt almost nothing."""
    n_epochs: int = 10
    """Passes over each rollout. The learner is compute-bound (a pass cost 7.5–9.5 µs per sample for the two
    128×128 MLPs on one busy core), so this sets most of the training's speed; but 64 envs × 32 steps at 4 epochs
    learnt less per env step than these defaults (held-out success after 500k steps under the curriculum, seeds
    0–2: 0.27/0.41/0.25 against 0.37/0.41/0.45; ``docs/benchmarks.md``, learning per step)."""
    learning_rate: float = 3e-4
    """Adam step size (constant: schedules are distorted by resumes and by GAIL's rounds)."""
    gamma: float = 0.99
    """Discount factor (a 5 s horizon at 20 Hz; 0.995 let the car settle into standing still in a trial)."""
    gae_lambda: float = 0.95
    """GAE λ."""
    clip_range: float = 0.2
    """PPO ratio clip."""
    ent_coef: float = 0.0
    """Entropy bonus."""
    vf_coef: float = 0.5
    """Value-loss weight."""
    max_grad_norm: float = 0.5
    """Gradient clipping."""
    target_kl: float | None = None
    """Stop an update early past this KL (None: never)."""
    net_arch: tuple[int, ...] = (128, 128)
    """Hidden layers of the separate actor and critic MLPs."""
    activation: Literal["tanh", "relu"] = "tanh"
    """Hidden activation."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy (from scratch; SB3's default. -0.5 explored too
    little: the car rarely found full throttle)."""
    torch_threads: int = 1
    """torch intra-op threads (1 is fastest for these small networks)."""
    action_head: Literal["gaussian", "mixture"] = "gaussian"
    """The actor's action distribution: SB3's diagonal Gaussian, or a mixture of ``mixture_components`` diagonal
    Gaussians (:mod:`demo_rl.policies.mixture`) for demonstrations whose labels have several modes in one state (a clone
    of those with a Gaussian head averages the modes)."""
    mixture_components: int = 2
    """Components of the mixture head (at least 2; used only with ``action_head: mixture``)."""

    def __post_init__(self) -> None:
        if self.action_head == "mixture" and self.mixture_components < 2:
            raise ConfigError(f"ppo.mixture_components must be at least 2, got {self.mixture_components}")


@dataclass(frozen=True)
class FrozenBase:
    """The frozen start policy a residual-over-init policy corrects (:mod:`demo_rl.policies.frozen_base`)."""

    policy: PPOConfig
    """The start policy's architecture (its card's ``policy``: net_arch, activation, action head)."""
    scale: float
    """The bound of the correction: the mean action is ``base + scale · tanh(·)``."""


def policy_kwargs(ppo: PPOConfig, base: FrozenBase | None = None) -> dict[str, Any]:
    """SB3 ``policy_kwargs``: separate actor and critic MLPs of ``ppo.net_arch``, and Adam's fused kernel; with a
    ``base``, the residual-over-init policy's settings (its correction head is always a Gaussian).

    The fused Adam is the same algorithm as SB3's default (``torch.optim.Adam``, eps 1e-5) in one kernel per step
    instead of a loop over the parameters: 0.19 ms instead of 0.61 ms per step for these networks on this CPU.
    """
    import torch as th

    act = {"tanh": th.nn.Tanh, "relu": th.nn.ReLU}[ppo.activation]
    arch = list(ppo.net_arch)
    kwargs: dict[str, Any] = {
        "net_arch": {"pi": arch, "vf": arch},
        "activation_fn": act,
        "log_std_init": ppo.log_std_init,
        "optimizer_kwargs": {"eps": 1e-5, "fused": True},
    }
    if base is not None:
        kwargs |= {
            "base_net_arch": list(base.policy.net_arch),
            "base_activation": base.policy.activation,
            "base_components": base.policy.mixture_components if base.policy.action_head == "mixture" else 0,
            "residual_scale": float(base.scale),
        }
    elif ppo.action_head == "mixture":
        kwargs["n_components"] = ppo.mixture_components
    return kwargs


def frozen_base_of(policy: Any) -> FrozenBase | None:
    """The :class:`FrozenBase` a residual-over-init ``policy`` (or model) was built with (what
    :func:`policy_kwargs` gave it), or None for every other policy."""
    policy = getattr(policy, "policy", policy)
    components = getattr(policy, "base_components", None)
    if components is None:
        return None
    arch = PPOConfig(
        net_arch=tuple(policy.base_net_arch),
        activation=policy.base_activation,
        action_head="mixture" if components else "gaussian",
        mixture_components=components or 2,
    )
    return FrozenBase(policy=arch, scale=float(policy.residual_scale))


def policy_class(ppo: PPOConfig, base: FrozenBase | None = None) -> Any:
    """The SB3 policy of ``ppo.action_head``: ``"MlpPolicy"`` or
    :class:`~demo_rl.policies.mixture.MixtureActorCriticPolicy`; with a ``base``,
    :class:`~demo_rl.policies.frozen_base.ResidualOverBasePolicy`."""
    if base is not None:
        from demo_rl.policies.frozen_base import ResidualOverBasePolicy

        return ResidualOverBasePolicy
    if ppo.action_head == "mixture":
        from demo_rl.policies.mixture import MixtureActorCriticPolicy

        return MixtureActorCriticPolicy
    return "MlpPolicy"


def make_ppo(
    ppo: PPOConfig,
    venv: Any,
    seed: int,
    *,
    algo: Any = None,
    tensorboard_log: str | None = None,
    base: FrozenBase | None = None,
    **extra: Any,
) -> Any:
    """An SB3 PPO model (or subclass ``algo``, e.g. :class:`~demo_rl.finetune.ppo.DemoPPO`) on ``venv``; with a
    ``base``, a residual over that frozen start policy (its weights are copied in afterwards)."""
    if algo is None:
        from stable_baselines3 import PPO

        algo = PPO
    return algo(
        policy_class(ppo, base),
        venv,
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        learning_rate=ppo.learning_rate,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        clip_range=ppo.clip_range,
        ent_coef=ppo.ent_coef,
        vf_coef=ppo.vf_coef,
        max_grad_norm=ppo.max_grad_norm,
        target_kl=ppo.target_kl,
        policy_kwargs=policy_kwargs(ppo, base),
        seed=seed,
        device="cpu",
        verbose=0,
        tensorboard_log=tensorboard_log,
        **extra,
    )


def set_action_std(policy: Any, std: float) -> None:
    """Set the state-independent action std of an SB3 actor-critic ``policy`` (every component's, for a mixture
    head) to ``std``."""
    import torch as th

    with th.no_grad():
        policy.log_std.fill_(math.log(std))
