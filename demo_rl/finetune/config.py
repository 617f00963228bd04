"""Settings of a fine-tuning run (frozen dataclasses; YAML only at the CLI edge)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters. The defaults are the fast configuration measured by ``demo-rl bench train``."""

    n_envs: int = 16
    """Environments stepped together in one process (DummyVecEnv)."""
    n_steps: int = 256
    """Steps per env per rollout (rollout size = n_envs × n_steps)."""
    batch_size: int = 1024
    """Minibatch size of the gradient steps."""
    n_epochs: int = 5
    """Passes over each rollout."""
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
    log_std_init: float = -0.5
    """Initial log standard deviation of the Gaussian policy (from scratch)."""
    torch_threads: int = 1
    """torch intra-op threads (1 is fastest for these small networks)."""


@dataclass(frozen=True)
class WarmupConfig:
    """Critic warm-up for a pretrained actor: value-only updates with the actor frozen."""

    rollouts: int = 0
    """Rollouts of value-only updates before the actor learns (0 disables; ``finetune --init`` defaults to 5)."""


@dataclass(frozen=True)
class RegulariserConfig:
    """Keep the fine-tuned actor close to the demonstrations or the pretrained policy early on."""

    kind: Literal["none", "bc", "kl"] = "none"
    """``bc``: add the demos' negative log-likelihood (ML-Agents' ``behavioral_cloning``); ``kl``: add
    KL(pretrained ‖ current) on the rollout's observations."""
    strength: float = 0.5
    """Loss weight at step 0."""
    fade_steps: int = 200_000
    """Env steps over which the weight fades linearly to zero."""
    batch_size: int = 512
    """Demo samples per gradient step (``bc``)."""


@dataclass(frozen=True)
class GailRewardConfig:
    """Keep a GAIL discriminator's reward during fine-tuning, normalised and mixed with the env reward."""

    strength: float = 0.0
    """Weight of the normalised GAIL reward at step 0 (0 disables)."""
    fade_steps: int = 0
    """Env steps over which it fades to zero (0: constant)."""


@dataclass(frozen=True)
class FinetuneConfig:
    """Everything a ``demo-rl finetune`` run needs besides the curriculum."""

    vehicle: Literal["car", "drone"] = "car"
    """Which vehicle."""
    steps: int = 1_000_000
    """Total env steps."""
    seed: int = 0
    """Seed of the model, the envs' maps and the curriculum's rehearsal draws."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyperparameters."""
    warmup: WarmupConfig = field(default_factory=WarmupConfig)
    """Critic warm-up."""
    regulariser: RegulariserConfig = field(default_factory=RegulariserConfig)
    """BC or KL regulariser."""
    gail_reward: GailRewardConfig = field(default_factory=GailRewardConfig)
    """GAIL reward mixing."""
    checkpoint_every: int = 100_000
    """Env steps between checkpoints (and at the end)."""
    lidar: bool = True
    """Lidar in the observation (off for ablations)."""
    eval_every: int = 0
    """Env steps between evaluations on held-out random maps (learning curves in eval.csv); 0 disables."""
    eval_episodes: int = 10
    """Held-out maps per evaluation."""
    eval_difficulty: float = 1.0
    """Difficulty of the held-out maps."""
    eval_time_limit_s: float = 150.0
    """Time limit of the evaluation episodes (simulated s)."""
    eval_seed: int = 20_000_000
    """First seed of the held-out maps (far from the training seeds, so never a training map)."""
