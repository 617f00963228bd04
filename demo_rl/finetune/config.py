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
    "JSRLConfig",
    "PPOConfig",
    "RegulariserConfig",
    "ResidualConfig",
    "WarmupConfig",
    "fade_weight",
]

QUANTISED = "-quantised"
"""A guide name ending in this drives the named driver with keyboard-like actions (``quantise=True``)."""


def fade_weight(fade_steps: int, steps: int) -> float:
    """The one meaning of every ``fade_steps`` (regulariser, GAIL reward, Jump-Start RL): the share of a weight left
    after ``steps`` env steps, falling linearly from 1 to 0 over ``fade_steps``; 0 never fades.

    Before, the regulariser read ``fade_steps: 0`` as "gone after one step" (hence ``fade_steps: 1000000000`` in
    recipes for a pull that stays); :data:`FADE_MIGRATION` is what a run folder of that time is told."""
    return 1.0 if fade_steps == 0 else max(0.0, 1.0 - steps / fade_steps)


FADE_MIGRATION = (
    "regulariser.fade_steps 0 meant 'gone after one step' before demo-rl's fade_steps had one meaning and now means "
    "'never fades'; set regulariser.kind: none for the old behaviour, or a number of steps"
)
"""The one line a ``config.json`` from before :func:`fade_weight` with ``regulariser.fade_steps: 0`` gets."""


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


@dataclass(frozen=True)
class JSRLConfig:
    """Jump-Start RL (Uchendu et al. 2023): a share of the training episodes starts with a scripted guide driving,
    and the policy takes over at a random time, so that PPO practises from states along the guide's routes (the
    hairpin entries and tight spots a policy that crashes early never reaches) as well as from the start.

    The guide's steps happen inside ``reset`` (:class:`~demo_rl.finetune.jsrl.JumpStartWrapper`): PPO never sees
    them, and the first observation of the episode is the one at the handover. The simulated time the guide drove
    counts toward the time limit and the stall limit as usual.
    """

    guide: str = "heuristic"
    """The guide: a name of :data:`demo_rl.agents.SCRIPTED_DRIVERS` (``heuristic``, ``reference``,
    ``human-model``), optionally with ``-quantised`` (keyboard-like -1/0/+1 actions, as a human demonstrator
    drives), e.g. ``heuristic-quantised``.
    ``reference`` builds a reference trajectory at its first episode on every map, which is slow on random maps."""
    probability: float = 0.0
    """Share of the training episodes that start with the guide, in [0, 1]; 0 disables Jump-Start RL."""
    max_guide_s: float = 20.0
    """The handover time is drawn uniformly from 0, 0.05, …, ``max_guide_s`` simulated seconds (whole control
    steps; 0 is an unguided start). If the guide's episode ends before the handover (at the goal, the stall limit or
    the time limit), the episode is restarted on the same map, unguided."""
    fade_steps: int = 0
    """Env steps (PPO's, not counting the guide's) over which ``fade`` shrinks linearly to 0 (0: it never fades;
    :func:`fade_weight`)."""
    fade: Literal["probability", "max_guide_s"] = "max_guide_s"
    """What fades: ``max_guide_s``, the guide's horizon, as in the JSRL paper's curriculum (handovers come
    earlier and earlier until the policy starts every episode), or the ``probability``."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.probability) and 0.0 <= self.probability <= 1.0):
            raise ConfigError(f"jsrl.probability must be in [0, 1], got {self.probability}")
        if not (math.isfinite(self.max_guide_s) and self.max_guide_s > 0):
            raise ConfigError(f"jsrl.max_guide_s must be a positive number of seconds, got {self.max_guide_s}")
        if self.fade_steps < 0:
            raise ConfigError(f"jsrl.fade_steps must be ≥ 0 (0: never fade), got {self.fade_steps}")
        name = self.guide.removesuffix(QUANTISED)
        if name != "heuristic":  # (the default driver needs no import of the drivers to be known)
            from demo_rl.agents import SCRIPTED_DRIVERS

            if name not in SCRIPTED_DRIVERS:
                names = ", ".join(f"{n}, {n}{QUANTISED}" for n in SCRIPTED_DRIVERS)
                raise ConfigError(f"jsrl.guide: unknown driver {self.guide!r} (known: {names})")

    @property
    def enabled(self) -> bool:
        """Whether any episode starts with the guide."""
        return self.probability > 0

    def at(self, steps: int) -> tuple[float, float]:
        """``(probability, max_guide_s)`` after ``steps`` env steps of training (``fade`` applied)."""
        w = fade_weight(self.fade_steps, steps)
        if self.fade == "probability":
            return self.probability * w, self.max_guide_s
        return self.probability, self.max_guide_s * w


_ENV_SET_ELSEWHERE = {
    "observation": "the top-level observation block gives it",
    "difficulty": "the curriculum's lessons set it",
    "unexpected_obstacles": "the curriculum's lessons set it",
}
"""``MazeEnvConfig`` fields a fine-tuning run sets elsewhere, so its ``env`` block may not."""


@dataclass(frozen=True)
class FinetuneConfig:
    """Everything a ``demo-rl finetune`` run needs besides the curriculum."""

    REMOVED_KEYS: ClassVar[dict[str, tuple[Any, str]]] = {"reward": (REMOVED_REWARD_OPTIONS, REMOVED_REWARD_MESSAGE)}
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
    """Train a correction of the heuristic driver instead of a whole policy (:mod:`demo_rl.policies.residual`).
    Not with ``gail_reward`` or the ``bc`` regulariser (their networks and demos observe without the base action); an
    ``--init`` policy must be a residual model of the same setting."""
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
    jsrl: JSRLConfig = field(default_factory=JSRLConfig)
    """Jump-Start RL: episodes that start with a scripted guide driving (:class:`JSRLConfig`; off by default). Not
    with ``residual`` (its driver would be reset at the handover, mid-route)."""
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
        if self.residual.enabled and self.gail_reward.strength > 0:
            raise ConfigError(
                "residual.base and gail_reward cannot be combined (the discriminator never saw the base action)"
            )
        if self.residual.enabled and self.regulariser.kind == "bc":
            raise ConfigError(
                "residual.base and regulariser.kind = bc cannot be combined (the demos hold whole actions)"
            )
        plain = MazeEnvConfig()
        for name, owner in _ENV_SET_ELSEWHERE.items():
            if getattr(self.env, name) != getattr(plain, name):
                raise ConfigError(f"env.{name}: not in the env block ({owner})")
        if self.residual.enabled and self.jsrl.enabled:
            raise ConfigError("residual.base and jsrl cannot be combined (the base driver would start mid-route)")

    def train_env_options(self) -> dict[str, Any]:
        """The keyword arguments this config gives the training envs (:class:`~demo_rl.envs.config.MazeEnvConfig`):
        ``env``'s fields besides the ones the run sets otherwise, and ``observation``."""
        options = {f.name: getattr(self.env, f.name) for f in fields(self.env) if f.name not in _ENV_SET_ELSEWHERE}
        return {**options, "observation": self.observation}
