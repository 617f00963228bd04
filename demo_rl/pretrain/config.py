"""Settings of a pretraining run (frozen dataclasses; YAML at the CLI edge, unknown keys rejected)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from demo_rl.finetune.config import PPOConfig

Method = Literal["bc", "gail", "bc+gail"]


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning (imitation's ``bc.BC``) on the PPO policy."""

    epochs: int = 100
    """Most passes over the training episodes (early stopping usually ends sooner)."""
    batch_size: int = 256
    """Transitions per gradient step."""
    learning_rate: float = 1e-3
    """Adam step size."""
    l2_weight: float = 0.0
    """Weight decay on the policy parameters."""
    ent_weight: float = 1e-3
    """Entropy bonus weight (imitation's default)."""
    validation_fraction: float = 0.2
    """Share of episodes held out for validation loss and early stopping (at least one episode)."""
    patience: int = 5
    """Stop after this many epochs without a better validation loss; the best epoch's weights are kept."""
    post_bc_std: float = 0.15
    """Action std set after BC, so that PPO's sampling does not wreck the clone (SB3 starts at std 1)."""


@dataclass(frozen=True)
class GAILConfig:
    """GAIL (imitation's ``GAIL``) with a PPO generator of the same architecture."""

    total_timesteps: int = 200_000
    """Generator env steps."""
    demo_batch_size: int = 1024
    """Expert transitions per discriminator update."""
    n_disc_updates_per_round: int = 4
    """Discriminator updates per generator rollout."""
    disc_learning_rate: float = 3e-4
    """Discriminator Adam step size (constant)."""
    reward: Literal["gail", "mixed"] = "gail"
    """``gail``: imitation's, the discriminator reward replaces the env's; ``mixed``: ML-Agents' — env reward
    plus ``strength`` × the GAIL reward normalised to unit variance."""
    strength: float = 0.1
    """Weight of the normalised GAIL reward in ``mixed`` mode."""
    difficulty: float = 0.3
    """Difficulty of the random maps the generator drives."""
    allow_variable_horizon: bool = True
    """Episodes end when the goal is reached, so lengths vary. GAIL then learns partly from episode ends (a
    known bias, imitation's guide on variable horizons); we accept it because ending at the goal is the task,
    and in ``mixed`` mode the env reward keeps the true termination incentive. Recorded in meta.json."""


@dataclass(frozen=True)
class PretrainConfig:
    """A pretraining run."""

    method: Method = "bc"
    """bc, gail, or bc+gail (BC warm start, then GAIL)."""
    vehicle: Literal["car", "drone"] = "car"
    """Which vehicle the demos and the policy are for."""
    seed: int = 0
    """Seed of the split, the policy initialisation and GAIL's rollouts."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """Architecture (and GAIL's generator hyperparameters): the same as fine-tuning's, so the policy continues."""
    bc: BCConfig = field(default_factory=BCConfig)
    """Behaviour cloning."""
    gail: GAILConfig = field(default_factory=GAILConfig)
    """GAIL."""
    eval_maps: tuple[str, ...] = ("A", "B", "C")
    """Validation maps for the success rate reported after training (never D or E)."""
    lidar: bool = True
    """Lidar in the observation. When off, the demos' lidar slots are zeroed too, as the env's are (ablations)."""
