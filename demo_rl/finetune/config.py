"""Settings of a fine-tuning run (frozen dataclasses; YAML only at the CLI edge)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Literal

from demo_rl.envs.config import MazeEnvConfig, ObservationConfig, training_env, training_observation
from demo_rl.envs.reward import REMOVED_REWARD_MESSAGE, REMOVED_REWARD_OPTIONS
from demo_rl.errors import ConfigError
from demo_rl.policies.ppo import PPOConfig
from demo_rl.policies.residual import ResidualConfig
from demo_rl.vehicles import DEFAULT_VEHICLE, Vehicle

__all__ = [
    "FinetuneConfig",
    "GAILRewardConfig",
    "PPOConfig",
    "RegulariserConfig",
    "ResidualConfig",
    "WarmupConfig",
    "fade_weight",
]


def fade_weight(fade_steps: int, steps: int) -> float:
    """The one meaning of every ``fade_steps`` (regulariser, GAIL reward): the share of a weight left
    after ``steps`` env steps, falling linearly from 1 to 0 over ``fade_steps``; 0 never fades.

    Before, the regulariser read ``fade_steps: 0`` as "gone after one step" (hence ``fade_steps: 1000000000`` in
    recipes for a pull that stays); :data:`FADE_MIGRATION` is what a run folder of that time is told."""
    return 1.0 if fade_steps == 0 else max(0.0, 1.0 - steps / fade_steps)


FADE_MIGRATION = (
    "regulariser.fade_steps 0 meant 'gone after one step' before demo-rl's fade_steps had one meaning and now means "
    "'never fades'; set regulariser.kind: none for the old behaviour, or a number of steps"
)
"""The one line a ``config.json`` from before :func:`fade_weight` with ``regulariser.fade_steps: 0`` gets."""


REMOVED_JSRL_FIELDS = ("guide", "probability", "max_guide_s", "fade_steps", "fade")
"""The removed ``jsrl`` block's fields."""


def jsrl_is_off(block: Any) -> bool:
    """Whether a removed ``jsrl`` block leaves Jump-Start RL off (no ``probability`` or 0, every key one of
    :data:`REMOVED_JSRL_FIELDS`): such a block (every committed run's) loads as it trained; one that turns it on
    is refused."""
    if not isinstance(block, dict):
        return False
    return set(block) <= set(REMOVED_JSRL_FIELDS) and block.get("probability", 0.0) in (0, 0.0)


REMOVED_JSRL_MESSAGE = (
    "Jump-Start RL was removed: its experiment lost and no recipe used it (docs/experiments.md); delete the jsrl block"
)
"""What a config that still turns Jump-Start RL on is told."""


@dataclass(frozen=True)
class WarmupConfig:
    """Critic warm-up for a pretrained actor: value-only updates with the actor frozen."""

    rollouts: int | None = None
    """Rollouts of value-only updates before the actor learns (0 disables; None: :data:`INIT_WARMUP_ROLLOUTS` for a
    run from a pretrained policy, ``--init``, and 0 from scratch; a run's ``config.json`` holds the number)."""

    def resolved(self, pretrained: bool) -> WarmupConfig:
        """This block with ``rollouts`` a number (None's meaning applied)."""
        if self.rollouts is not None:
            return self
        return WarmupConfig(rollouts=INIT_WARMUP_ROLLOUTS if pretrained else 0)


INIT_WARMUP_ROLLOUTS = 5
"""Critic warm-up rollouts of a run from a pretrained policy unless its config says otherwise."""

MAX_N_ENVS = 256
"""The most training envs a run may step (``ppo.n_envs``, ``--n-envs``): they step in one process, one after the
other, so more only costs memory and start-up time (16, the default, already keeps 2 cores busy)."""


@dataclass(frozen=True)
class RegulariserConfig:
    """Keep the fine-tuned actor close to the demonstrations or the pretrained policy early on."""

    kind: Literal["none", "bc", "kl"] = "none"
    """``bc``: add the demos' negative log-likelihood (ML-Agents' ``behavioral_cloning``); ``kl``: add
    KL(pretrained ‖ current) on the rollout's observations. A residual run (``residual.base``) without ``--init``
    pulls toward its fresh policy instead, i.e. toward a correction of about 0: the driver's own actions."""
    strength: float = 0.5
    """Loss weight at step 0."""
    fade_steps: int = 200_000
    """Env steps over which the weight fades linearly to zero (0: it never fades; :func:`fade_weight`)."""
    batch_size: int = 512
    """Demo samples per gradient step (``bc``)."""

    def __post_init__(self) -> None:
        if self.fade_steps < 0:
            raise ConfigError(f"regulariser.fade_steps must be ≥ 0 (0: never fade), got {self.fade_steps}")


@dataclass(frozen=True)
class GAILRewardConfig:
    """Keep GAIL's discriminator reward while fine-tuning (ML-Agents' ``gail`` reward signal).

    The reward PPO sees is the environment's plus ``strength`` × the discriminator's reward normalised to unit
    variance by a running estimate; the weight fades linearly to zero over ``fade_steps``. The discriminator is
    frozen (the one GAIL pretraining saved); progress logs and the curriculum see the environment's reward only.
    """

    strength: float = 0.0
    """Weight of the normalised GAIL reward at step 0 (0 disables it)."""
    fade_steps: int = 0
    """Env steps over which the weight fades linearly to zero (0: it never fades; :func:`fade_weight`)."""
    reward_net: str | None = None
    """A ``reward_net.pt`` written by ``demo-rl pretrain --method gail|bc+gail`` (None: the one in the
    ``--init`` run folder)."""

    def __post_init__(self) -> None:
        if self.fade_steps < 0:
            raise ConfigError(f"gail_reward.fade_steps must be ≥ 0 (0: never fade), got {self.fade_steps}")


_ENV_SET_ELSEWHERE = {
    "observation": "the top-level observation block gives it",
    "difficulty": "the curriculum's lessons set it",
    "unexpected_obstacles": "the curriculum's lessons set it",
}
"""``MazeEnvConfig`` fields a fine-tuning run sets elsewhere, so its ``env`` block may not."""


@dataclass(frozen=True)
class FinetuneConfig:
    """Everything a ``demo-rl finetune`` run needs besides the curriculum."""

    REMOVED_KEYS: ClassVar[dict[str, tuple[Any, str]]] = {
        "reward": (REMOVED_REWARD_OPTIONS, REMOVED_REWARD_MESSAGE),
        "jsrl": (jsrl_is_off, REMOVED_JSRL_MESSAGE),
    }
    """Keys that are gone (:func:`demo_rl.config.from_dict` refuses them unless they hold their old default)."""
    MOVED_KEYS: ClassVar[dict[str, str]] = {k: "env" for k in ("progress_reward", "stall_timeout_s", "stall_penalty")}
    """Top-level keys of old files that :func:`demo_rl.config.from_dict` moves into their block."""
    MERGED_BLOCKS: ClassVar[tuple[str, ...]] = ("env",)
    """Blocks whose keys :func:`demo_rl.config.from_dict` lays over the field's default (the preset)."""

    vehicle: Vehicle = DEFAULT_VEHICLE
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
    gail_reward: GAILRewardConfig = field(default_factory=GAILRewardConfig)
    """A GAIL reward mixed into the environment's."""
    residual: ResidualConfig = field(default_factory=ResidualConfig)
    """Train a correction of a base instead of a whole policy. ``base: heuristic``: of the heuristic driver
    (:mod:`demo_rl.policies.residual`); not with ``gail_reward`` or the ``bc`` regulariser (their networks and demos
    observe without the base action); an ``--init`` policy must be a residual model of the same setting.
    ``base: init``: of the frozen ``--init`` policy (:mod:`demo_rl.policies.frozen_base`: the clone's
    deterministic action plus a zero-initialised correction within ±``scale``; the clone's weights never change);
    needs an ``--init`` that is an ordinary policy (not a residual, not an ensemble); ``ppo.action_head`` is the
    ``--init``'s as for any ``--init`` run, the correction's head is a Gaussian; the observation stays the env's, so
    ``gail_reward`` and both regularisers apply as for a plain run."""
    init_std: float | None = None
    """Set the ``--init`` policy's action standard deviation to this before fine-tuning starts (``None``: keep the
    one in its zip; pretraining leaves ``bc.post_bc_std``, 0.15). Every component's for a mixture head. On the car
    the sampled actions of a DAgger clone at std 0.15 reached the goal in 23 of 40 training episodes that its
    deterministic actions finished 33 times, and at std 0.05 34 times (a DAgger car clone, difficulty 0.85, stall
    limit 30 s; ``docs/experiments.md``): PPO learns from the sampled ones. The shipped car used 0.05. Needs
    ``--init``."""
    checkpoint_every: int = 100_000
    """Env steps between checkpoints (and at the end)."""
    observation: ObservationConfig = field(default_factory=training_observation)
    """What the policy observes (:class:`~demo_rl.envs.config.ObservationConfig`): the training and evaluation
    envs are built with it, and it must be the ``--init`` policy's (its model card says;
    ``demo-rl finetune --init`` takes the card's when the config file has no ``observation`` block). Default:
    :data:`~demo_rl.envs.config.TRAINING_OBSERVATION`, the paper's observation plus the standstill clock. A block
    gives the whole observation: fields it leaves out take :class:`~demo_rl.envs.config.ObservationConfig`'s
    defaults (the paper's; write ``standstill_time: false`` for the paper's observation)."""
    env: MazeEnvConfig = field(default_factory=training_env)
    """The training envs' task (:class:`~demo_rl.envs.config.MazeEnvConfig`): default
    :data:`~demo_rl.envs.config.TRAINING_ENV`, the paper's task with ``progress_reward`` 0.3, ``stall_timeout_s`` 8
    and ``stall_penalty`` 5; a block sets only the keys it names (``env: {stall_timeout_s: 30}`` keeps the rest of
    the preset; ``env: {progress_reward: 0, stall_timeout_s: 0, stall_penalty: 0}`` is the paper's task). Not
    ``observation`` (the top-level block), ``difficulty`` or ``unexpected_obstacles`` (the curriculum's lessons).
    Files from before the block set ``progress_reward``, ``stall_timeout_s`` and ``stall_penalty`` at the top level:
    they load with the same meaning (:attr:`MOVED_KEYS`)."""
    eval_every: int = 0
    """Env steps between evaluations on held-out random maps, of the deterministic and the sampled policy (learning
    curves and their gap in eval.csv, :mod:`demo_rl.finetune.diagnostics`); 0 disables."""
    eval_episodes: int = 10
    """Held-out maps per evaluation."""
    eval_difficulty: float = 1.0
    """Difficulty of the held-out maps."""
    eval_time_limit_s: float = 150.0
    """Time limit of the evaluation episodes (simulated s)."""
    eval_seed: int = 20_000_000
    """First seed of the held-out maps (far from the training seeds, so never a training map)."""

    def __post_init__(self) -> None:
        for name, low in (("steps", 1), ("checkpoint_every", 1), ("seed", 0)):
            if getattr(self, name) < low:
                raise ConfigError(f"{name} must be at least {low}, got {getattr(self, name)}")
        if self.ppo.n_envs < 1:
            raise ConfigError(f"ppo.n_envs must be at least 1, got {self.ppo.n_envs}")
        if self.ppo.n_envs > MAX_N_ENVS:
            raise ConfigError(
                f"ppo.n_envs must be at most {MAX_N_ENVS} (the envs step in one process), got {self.ppo.n_envs}"
            )
        if self.init_std is not None and not (math.isfinite(self.init_std) and self.init_std > 0):
            raise ConfigError(f"init_std must be a positive number, got {self.init_std}")
        if self.residual.drives and self.gail_reward.strength > 0:
            raise ConfigError(
                "residual.base and gail_reward cannot be combined (the discriminator never saw the base action)"
            )
        if self.residual.drives and self.regulariser.kind == "bc":
            raise ConfigError(
                "residual.base and regulariser.kind = bc cannot be combined (the demos hold whole actions)"
            )
        plain = MazeEnvConfig()
        for name, owner in _ENV_SET_ELSEWHERE.items():
            if getattr(self.env, name) != getattr(plain, name):
                raise ConfigError(f"env.{name}: not in the env block ({owner})")

    def train_env_options(self) -> dict[str, Any]:
        """The keyword arguments this config gives the training envs (:class:`~demo_rl.envs.config.MazeEnvConfig`):
        ``env``'s fields besides the ones the run sets otherwise, and ``observation``."""
        options = {f.name: getattr(self.env, f.name) for f in fields(self.env) if f.name not in _ENV_SET_ELSEWHERE}
        return {**options, "observation": self.observation}
