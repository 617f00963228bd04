"""Constants and the task configuration shared by the maze envs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from demo_rl.envs.reward import REMOVED_REWARD_MESSAGE, REMOVED_REWARD_OPTIONS
from demo_rl.errors import ConfigError
from demo_rl.maps.generator import GeneratorConfig
from demo_rl.vehicles import VEHICLE_TABLE

CONTROL_DT = 0.05
"""Seconds of simulated time per env step (20 Hz control)."""
SUBSTEPS = 3
"""Physics sub-steps per env step (60 Hz physics)."""
TIME_LIMIT_S = 150.0
"""Simulated seconds before truncation: the competition's "did not finish" time."""
CHECKPOINT_SCALE = 25.0
"""Checkpoint offsets are divided by this (m) ..."""
CHECKPOINT_CLIP = 4.0
"""... and clipped to ±this (so ±100 m)."""
VELOCITY_SCALE = 20.0
"""Velocities are divided by this (m/s) ..."""
VELOCITY_CLIP = 2.0
"""... and clipped to ±this."""
RANDOM_MAP_SEEDS = 10_000_000
"""Random maps drawn at reset come from generator seeds below this; evaluation maps use seeds at or above it,
so an evaluation map is never a training map."""
LIDAR_RANGE = 30.0
"""Lidar range (m); rays report distance / range in [0, 1]."""
STANDSTILL_SPEED = 0.5
"""A vehicle whose observed speed is below this (m/s) is standing still (``ObservationConfig.standstill_time``)."""
STANDSTILL_SCALE = 4.0
"""The standstill time is divided by this (s) and clipped to 1."""


CRASH_PENALTY = {name: info.crash_penalty for name, info in VEHICLE_TABLE.items()}
"""Reward lost per crash, by vehicle (the paper's: -3 for the car, -0.1 for the drone)."""


@dataclass(frozen=True)
class ObservationConfig:
    """What the observation holds beyond the paper's checkpoints, velocity, lidar (and the drone's acceleration).

    One definition for the env (``MazeEnvConfig.observation``), pretraining and fine-tuning (their
    ``observation`` blocks) and the model card stored in every model zip (:mod:`demo_rl.policies.card`), so a
    policy always drives with the observation it learnt from.
    """

    lidar: bool = True
    """Include the lidar rays in the observation (turn off for ablations; the slots are then zero)."""
    standstill_time: bool = False
    """Append how long the vehicle has been standing still (observed speed below :data:`STANDSTILL_SPEED`, for
    consecutive steps; 0 after ``reset`` and whenever it moves), / ``standstill_scale`` s, clipped to 1. A
    feed-forward policy that stops against a wall otherwise sees the same observation every step and repeats
    the same action for ever; with the clock its input keeps changing, and "stuck for two seconds" is a state
    that imitation can label."""
    standstill_hold: float = 0.0
    """With ``standstill_time``: moving for less than this long (s) does not restart the clock, so that a car
    bouncing off the wall it is stuck against (above :data:`STANDSTILL_SPEED` for a step or two) keeps counting.
    0: every moving step restarts it."""
    standstill_scale: float = STANDSTILL_SCALE
    """With ``standstill_time``: the clock's seconds are divided by this (and clipped to 1)."""

    def __post_init__(self) -> None:
        hold, scale = self.standstill_hold, self.standstill_scale
        if not (math.isfinite(hold) and hold >= 0):
            raise ConfigError(f"observation.standstill_hold must be a number of seconds ≥ 0, got {hold}")
        if not (math.isfinite(scale) and scale > 0):
            raise ConfigError(f"observation.standstill_scale must be a positive number of seconds, got {scale}")
        if not self.standstill_time and (hold != 0.0 or scale != STANDSTILL_SCALE):
            raise ConfigError("observation.standstill_hold and standstill_scale need standstill_time: true")

    def describe(self) -> str:
        """``lidar, standstill clock (hold 0.5 s, scale 8 s)``: for error messages."""
        parts = ["lidar" if self.lidar else "no lidar"]
        if self.standstill_time:
            parts.append(f"standstill clock (hold {self.standstill_hold:g} s, scale {self.standstill_scale:g} s)")
        return ", ".join(parts)


TRAINING_OBSERVATION = ObservationConfig(standstill_time=True, standstill_hold=0.5, standstill_scale=8.0)
"""What ``pretrain``, ``finetune``, ``train`` and ablation cells observe unless their config gives an
``observation`` block: the paper's observation plus the standstill clock (hold 0.5 s, scale 8 s). Measured
(``docs/experiments.md``, issue 23): every failed training episode of a fine-tuned clone ended standing against a
wall, and with the clock the same BC clone finished 55 % of 20 validation maps instead of 35 % and its PPO run 80 %
instead of 55 %. The env's own default stays the paper's observation (:class:`ObservationConfig`)."""


def training_observation() -> ObservationConfig:
    """:data:`TRAINING_OBSERVATION` (a ``default_factory``)."""
    return TRAINING_OBSERVATION


class StandstillClock:
    """The standstill count of ``ObservationConfig.standstill_time``, advanced on the observation's own float32
    velocity slots. The env and an agent that keeps the clock itself (:class:`~demo_rl.agents.ModelAgent`,
    the demo loaders of :mod:`demo_rl.pretrain.dataset`) all advance one of these, so they agree exactly.

    Args:
        dt: seconds per control step.
        hold: moving for less than this long (s) does not restart the count (``ObservationConfig.standstill_hold``);
            0: any step at :data:`STANDSTILL_SPEED` or faster restarts it.
        scale: the value is the count's seconds / this, clipped to 1 (``ObservationConfig.standstill_scale``).
    """

    def __init__(self, dt: float, hold: float = 0.0, scale: float = STANDSTILL_SCALE) -> None:
        self.dt, self.scale = dt, scale
        self.hold_steps = max(1, round(hold / dt))
        self.reset()

    def reset(self) -> None:
        """Back to 0 (an episode's first observation)."""
        self.steps = 0
        self.moving = 0

    def advance(self, velocity: np.ndarray) -> None:
        """Count one more step after an observation with ``velocity`` (its two scaled velocity slots): standing
        still, or moving for fewer than ``hold`` consecutive steps (a bump against a wall), counts on; the
        ``hold``-th consecutive moving step restarts the count at 0."""
        vx, vy = float(velocity[0]), float(velocity[1])
        if vx * vx + vy * vy < (STANDSTILL_SPEED / VELOCITY_SCALE) ** 2:
            self.moving = 0
            self.steps += 1
            return
        self.moving += 1
        self.steps = 0 if self.moving >= self.hold_steps else self.steps + 1

    @property
    def value(self) -> float:
        """The observation's standstill slot: the count's seconds / ``scale``, clipped to 1."""
        return min(1.0, self.steps * self.dt / self.scale)


@dataclass(frozen=True)
class MazeEnvConfig:
    """Task settings shared by both vehicles (env keyword arguments), the reward's among them: ``time_penalty``,
    ``progress_reward`` and ``stall_penalty`` here, the crash penalty per vehicle (:data:`CRASH_PENALTY`)."""

    REMOVED_KEYS: ClassVar[dict[str, tuple[Any, str]]] = {"reward": (REMOVED_REWARD_OPTIONS, REMOVED_REWARD_MESSAGE)}
    """Keys that are gone (:func:`demo_rl.config.from_dict` refuses them unless they hold their old default)."""

    difficulty: float = 0.5
    """Difficulty of random maps, in [0, 1] (ignored for a fixed map)."""
    n_checkpoints: int = 4
    """How many upcoming checkpoints the observation holds."""
    checkpoint_spacing: float = 6.0
    """Longest distance between consecutive checkpoints (m); long path legs are subdivided."""
    checkpoint_radius: float = 3.0
    """A checkpoint is passed when the vehicle's centre comes this close (m)."""
    time_penalty: float = 0.1
    """Reward lost per simulated second."""
    progress_reward: float = 0.0
    """Reward per metre by which the remaining planned path (vehicle → next checkpoint → … → goal) got shorter
    in a step; negative when it grew. Potential-based shaping (Ng et al., 1999): over an episode it sums to
    ``progress_reward × (path length at the start − at the end)``, so it cannot pay for loops. 0: the paper's
    reward."""
    stall_timeout_s: float = 0.0
    """End the episode (``terminated``, ``info["stalled"]``) once this many simulated seconds pass without a
    checkpoint being passed; 0: never (the paper's task). A training device: a policy that stands still or
    pushes against a wall ends its episode instead of filling the rollout with 3000 idle steps."""
    stall_penalty: float = 0.0
    """Reward lost when the episode ends for stalling (so that standing still is worse than trying)."""
    time_limit_s: float = TIME_LIMIT_S
    """Truncation time (simulated seconds)."""
    unexpected_obstacles: int = 0
    """Obstacles added after planning (seen by the lidar and the physics, not by the planner)."""
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    """What the observation holds (:class:`ObservationConfig`)."""
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    """Random map settings."""

    def __post_init__(self) -> None:
        if not (0.0 <= self.difficulty <= 1.0):
            raise ConfigError(f"difficulty must be in [0, 1], got {self.difficulty}")
        if self.n_checkpoints < 1:
            raise ConfigError(f"n_checkpoints must be at least 1, got {self.n_checkpoints}")
        for name in ("stall_timeout_s", "stall_penalty"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be ≥ 0, got {getattr(self, name)}")
        for name in ("checkpoint_spacing", "checkpoint_radius", "time_limit_s"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)}")
        if self.unexpected_obstacles < 0:
            raise ConfigError(f"unexpected_obstacles must be ≥ 0, got {self.unexpected_obstacles}")


TRAINING_ENV = MazeEnvConfig(progress_reward=0.3, stall_timeout_s=8.0, stall_penalty=5.0)
"""The task ``finetune``, ``train`` and ablation cells train on unless their config's ``env`` block says otherwise:
the paper's task plus two training devices. ``progress_reward`` 0.3: without the shaping PPO from scratch stopped
driving on 2 of 3 seeds (held-out success after 200k steps at difficulty 0.1, seeds 0–2: 67 %, 0 %, 0 %; with 0.1:
80 %, 33 %, 0 %; with 0.3: 33 %, 43 %, 90 %), and BC-seeded fine-tuning could unlearn driving to avoid the crash
penalty. ``stall_timeout_s`` 8 with ``stall_penalty`` 5: trained agents otherwise settled into standing still against
a wall (deterministic throttle 0): with γ = 0.99 the time penalty of waiting out 150 s is invisible, a crash while
backing out is not. Evaluation never depends on the reward and never stops for stalling. The env's own defaults
stay the paper's task (:class:`MazeEnvConfig`)."""


def training_env() -> MazeEnvConfig:
    """:data:`TRAINING_ENV` (a ``default_factory``)."""
    return TRAINING_ENV
