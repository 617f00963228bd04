"""Settings of a pretraining run (frozen dataclasses; YAML at the CLI edge, unknown keys rejected)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from demo_rl.envs.config import ObservationConfig, training_observation
from demo_rl.errors import ConfigError
from demo_rl.policies.ppo import PPOConfig
from demo_rl.vehicles import DEFAULT_VEHICLE, Vehicle


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning (imitation's ``bc.BC``) on the PPO policy."""

    epochs: int = 100
    """Most passes over the training episodes (early stopping usually ends sooner)."""
    batch_size: int = 256
    """Transitions per gradient step. Training episodes that hold fewer transitions get the largest power of two that
    fits, and the run says so (:func:`~demo_rl.pretrain.dataset.fit_batch`; metrics.json's ``bc.batch_size``)."""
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
    """GAIL (imitation's ``GAIL``) with a PPO generator of the same architecture.

    Episodes end when the goal is reached, so lengths vary: imitation's ``allow_variable_horizon=True``. GAIL then
    learns partly from episode ends (a known bias, imitation's guide on variable horizons); we accept it because
    ending at the goal is the task, and in ``mixed`` mode the env reward keeps the true termination incentive.
    Recorded in meta.json."""

    REMOVED_KEYS: ClassVar[dict[str, tuple[Any, str]]] = {
        "allow_variable_horizon": (
            True,
            "gail.allow_variable_horizon was removed: episodes end at the goal, so GAIL's horizon is always "
            "variable (docs/experiments.md); delete the key",
        )
    }
    """Keys that are gone (:func:`demo_rl.config.from_dict` refuses them unless they hold their old default)."""

    total_timesteps: int = 200_000
    """Generator env steps."""
    demo_batch_size: int = 1024
    """Expert transitions per discriminator update (and generator transitions beside them). Training episodes that
    hold fewer transitions get the largest power of two that fits, and the run says so (a person's 6 episodes of
    557 transitions: 512; metrics.json's ``gail.demo_batch_size``)."""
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

    def __post_init__(self) -> None:
        for name in ("total_timesteps", "demo_batch_size", "n_disc_updates_per_round"):
            if getattr(self, name) < 1:
                raise ConfigError(f"gail.{name} must be at least 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class DAggerConfig:
    """DAgger (Ross et al. 2011) with a scripted expert that labels every state the learner visits.

    Round 0 lets the expert drive (β = 1); in round r ≥ 1 each step executes the expert's action with probability
    β_r = max(0, 1 − r / beta_rampdown_rounds) and the learner's deterministic action otherwise (imitation's
    ``LinearBetaSchedule``), and every visited state is labelled with the expert's action. After each round the
    policy trains ``epochs_per_round`` epochs of BC on everything gathered so far, and the round's weights are
    scored on validation maps; the best round's weights are kept.
    """

    expert: str = "heuristic"
    """The labelling expert. ``heuristic``: the scripted driver of ``demo_rl.drivers`` with ``rejoin_route`` on (it
    reads the map and the vehicle's state, which the policy does not see; when it re-plans it heads back to the
    observed checkpoints, so that its labels agree with the policy's observation). ``reference``: the tracker of
    each map's near-time-optimal reference trajectory (:mod:`demo_rl.reference`, solved once per map and cached;
    off its line it re-plans to the goal). Or a trained agent: a model
    zip, an ensemble zip (``demo-rl ensemble``) or a run folder, whose deterministic actions on the learner's own
    observations are the labels (policy distillation, e.g. of an ensemble into one network). A model expert must
    observe what the learner observes (or that less the standstill clock it is then given, as in ``evaluate``);
    the heuristic's ``expert_margin`` is refused with it."""
    expert_margin: float = 0.0
    """Extra distance (m) the expert keeps from walls: added to its line's clearance and to its safety distance
    (drone) or the swept outline's margin (car). A clone drives less precisely than its expert; the drone's
    crashes, which halve its acceleration, are where it loses its time."""
    rounds: int = 10
    """Rounds after round 0."""
    expert_episodes: int = 100
    """Episodes the expert drives in round 0."""
    episodes_per_round: int = 50
    """Episodes per later round."""
    beta_rampdown_rounds: int = 3
    """Rounds over which the share of expert actions falls from 1 to 0."""
    epochs_per_round: int = 4
    """BC epochs over the aggregated data after each round."""
    difficulty_min: float = 0.3
    """Training maps are random maps with a difficulty drawn uniformly from [difficulty_min, difficulty_max]."""
    difficulty_max: float = 1.0
    """Upper end of the training maps' difficulty."""
    serpentine_fraction: float = 0.0
    """Share of training maps that are serpentines (hairpin corridors; ``GeneratorConfig.serpentine_fraction``)."""
    stall_timeout_s: float = 8.0
    """A collection episode ends after this many simulated seconds without a checkpoint (a stuck learner would
    otherwise fill the data with one state)."""
    validation_maps: int = 20
    """Random maps at ``validation_difficulty`` scored after every round (map seeds from ``validation_seed``)."""
    validation_difficulty: float = 1.0
    """Difficulty of the validation maps."""
    validation_seed: int = 20_000_000
    """First map seed of the validation maps (never a training map: those stay below 10,000,000)."""
    validation_stall_s: float = 20.0
    """A validation episode counts as failed after this long without a checkpoint (0: only the 150 s limit)."""

    def __post_init__(self) -> None:
        if not self.expert.strip():
            raise ConfigError("dagger.expert must be 'heuristic' or a model file, got an empty string")
        if self.expert in ("heuristic-quantised", "human-model"):
            raise ConfigError(
                f"dagger.expert: use 'heuristic', not {self.expert!r} (DAgger's labels are never quantised)"
            )
        if self.expert != "heuristic" and self.expert_margin != 0.0:
            raise ConfigError(f"dagger.expert_margin is a setting of the heuristic expert, not of {self.expert!r}")
        for name in ("expert_episodes", "episodes_per_round", "beta_rampdown_rounds", "epochs_per_round"):
            if getattr(self, name) < 1:
                raise ConfigError(f"dagger.{name} must be ≥ 1, got {getattr(self, name)}")
        for name in ("rounds", "validation_maps", "stall_timeout_s", "validation_stall_s", "expert_margin"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"dagger.{name} must be ≥ 0, got {getattr(self, name)}")
        if not 0.0 <= self.difficulty_min <= self.difficulty_max <= 1.0:
            raise ConfigError(
                f"dagger difficulties need 0 ≤ difficulty_min ≤ difficulty_max ≤ 1, got "
                f"{self.difficulty_min} and {self.difficulty_max}"
            )
        for name in ("validation_difficulty", "serpentine_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"dagger.{name} must be in [0, 1], got {getattr(self, name)}")


@dataclass(frozen=True)
class HGDAggerConfig:
    """HG-DAgger (Kelly et al. 2019): the ``init`` policy trained on a person's corrections.

    The labels are the person's applied actions at the intervention steps of assisted demo files (``demo-rl
    record --assist``), aggregated over all given files, plus the original demos if given; the policy trains
    ``epochs`` epochs of BC (the ``bc`` section's batch size, learning rate and loss weights) on them.
    """

    init: str = ""
    """The policy to correct: a model zip or run folder (the one that drove the assisted sessions)."""
    epochs: int = 30
    """Passes of BC over the aggregated labels."""
    keep_handback_wait: bool = False
    """Also label the steps after the last key of each intervention (the person waiting for the 1 s hand-back,
    no key held); left out by default."""

    def __post_init__(self) -> None:
        if self.epochs < 1:
            raise ConfigError(f"hg_dagger.epochs must be at least 1, got {self.epochs}")


@dataclass(frozen=True)
class PretrainConfig:
    """A pretraining run."""

    method: str = "bc"
    """A registered pretraining method (:mod:`demo_rl.pretrain.methods`): bc, gail, bc+gail (BC warm start, then
    GAIL), dagger (an expert labels the learner's states) or hg-dagger (a person's corrections of a policy, from
    ``record --assist``); checked against the registry where a run or an ablation is set up."""
    vehicle: Vehicle = DEFAULT_VEHICLE
    """Which vehicle the demos and the policy are for."""
    seed: int = 0
    """Seed of the split, the policy initialisation and GAIL's rollouts."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """Architecture (and GAIL's generator hyperparameters): the same as fine-tuning's, so the policy continues."""
    bc: BCConfig = field(default_factory=BCConfig)
    """Behaviour cloning."""
    gail: GAILConfig = field(default_factory=GAILConfig)
    """GAIL."""
    dagger: DAggerConfig = field(default_factory=DAggerConfig)
    """DAgger with a scripted expert."""
    hg_dagger: HGDAggerConfig = field(default_factory=HGDAggerConfig)
    """HG-DAgger on a person's corrections."""
    eval_maps: tuple[str, ...] = ("A", "B", "C")
    """Validation maps for the success rate reported after training (never D or E)."""
    observation: ObservationConfig = field(default_factory=training_observation)
    """What the policy observes (:class:`~demo_rl.envs.config.ObservationConfig`). The envs observe it; the demos'
    observations get the standstill clock computed from their own velocities, as the env would, and with
    ``lidar: false`` their lidar slots are zeroed, as the env's are (ablations). Default:
    :data:`~demo_rl.envs.config.TRAINING_OBSERVATION`, the paper's observation plus the standstill clock; a block
    gives the whole observation (fields it leaves out take :class:`~demo_rl.envs.config.ObservationConfig`'s
    defaults, the paper's)."""

    def __post_init__(self) -> None:
        if not self.method.strip():
            raise ConfigError("method must name a pretraining method, got an empty string")
        if self.seed < 0:
            raise ConfigError(f"seed must be at least 0, got {self.seed}")
        if self.ppo.n_envs < 1:
            raise ConfigError(f"ppo.n_envs must be at least 1, got {self.ppo.n_envs}")
