"""Reward options of the maze task beyond the paper's (``MazeEnvConfig.reward``), and one step's reward by term.

The paper's reward is the default and these options are all off by default:

* ``progress_potential`` chooses what the ``progress_reward`` shaping measures: the remaining planned path
  (``"path"``, the default) or the distance to the goal through free space (``"geodesic"``,
  :mod:`demo_rl.planning.geodesic`);
* ``progress_discount`` makes that shaping the discounted form ``γ·Φ(s') − Φ(s)`` of Ng et al. (1999);
* ``crash_penalty_mode`` and ``crash_speed_penalty`` scale the crash penalty with the impact speed (Fuchs et al.
  2021 penalise wall contact by speed in Gran Turismo Sport) instead of, or besides, the flat
  :data:`~demo_rl.envs.config.CRASH_PENALTY`.

:class:`RewardConfig` is one definition for the env and fine-tuning (``FinetuneConfig.reward``), as
:class:`~demo_rl.envs.config.ObservationConfig` is for the observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from demo_rl.errors import ConfigError


@dataclass(frozen=True)
class RewardConfig:
    """What the ``progress_reward`` shaping measures, how it is discounted, and how crashes are penalised."""

    progress_potential: Literal["path", "geodesic"] = "path"
    """The distance ``d`` whose shrinkage ``progress_reward`` pays (the potential is ``Φ = −progress_reward · d``).
    ``path``: the remaining planned path, vehicle → next checkpoint → … → goal (measured to the next checkpoint,
    it drops by up to twice the checkpoint radius when a checkpoint is passed off its centre, and a line that cuts
    a corner gains less than it really does); ``geodesic``: the distance to the goal through free space, from a
    grid field computed once per map (:mod:`demo_rl.planning.geodesic`, with the vehicle's planning clearance;
    obstacles added after planning, ``unexpected_obstacles``, are not in it), whatever checkpoint comes next.
    Both are 0 once the goal is reached."""
    progress_discount: float | None = None
    """``None``: the shaping of a step is ``Φ(s') − Φ(s)``; a number γ in (0, 1]: ``γ·Φ(s') − Φ(s)``, which leaves
    the optimal policy of the γ-discounted return unchanged whatever ``Φ`` is (Ng et al. 1999) and should be the
    discount the learner optimises (``ppo.gamma``). The undiscounted form is not invariant under discounting: its
    discounted sum is ``Σ γᵗ (Φ(s_{t+1}) − Φ(s_t))``, which pays progress made early more than progress made late,
    i.e. it rewards greedy progress. With ``Φ = −k·d`` the discounted form is the undiscounted one plus
    ``k·(1 − γ)·d(s')`` per step. An episode that ends at the stall limit keeps its potential (the stall limit and
    penalty change the task anyway); at the goal ``Φ = 0``."""
    crash_penalty_mode: Literal["flat", "speed", "flat+speed"] = "flat"
    """``flat``: every crash costs the vehicle's :data:`~demo_rl.envs.config.CRASH_PENALTY` (the paper's: car 3,
    drone 0.1); ``speed``: ``crash_speed_penalty`` × the impact speed instead, so touching a wall at walking pace
    while backing out of a corner costs almost nothing and a crash at full speed a lot; ``flat+speed``: both."""
    crash_speed_penalty: float = 0.0
    """Reward lost per m/s of impact speed per crash, with ``crash_penalty_mode`` ``speed`` or ``flat+speed`` (0.3
    costs the car the paper's 3 at 10 m/s, half its top speed). The impact speed is the speed at which the contact
    point of the vehicle approaches the wall along the contact normal, read by the physics when the contact begins,
    before the collision impulse (:class:`~demo_rl.envs.physics.ContactCounter`): a head-on crash counts its full
    speed, a glancing touch little. It is recorded for crashes only (contacts that begin while the vehicle touches
    nothing), the largest over the contact's points."""

    def __post_init__(self) -> None:
        g = self.progress_discount
        if g is not None and not (math.isfinite(g) and 0.0 < g <= 1.0):
            raise ConfigError(f"reward.progress_discount must be in (0, 1] or null, got {g}")
        k = self.crash_speed_penalty
        if not (math.isfinite(k) and k >= 0.0):
            raise ConfigError(f"reward.crash_speed_penalty must be a number ≥ 0, got {k}")
        if self.crash_penalty_mode == "flat" and k > 0:
            raise ConfigError("reward.crash_speed_penalty needs crash_penalty_mode: speed or flat+speed")
        if self.crash_penalty_mode != "flat" and k == 0:
            raise ConfigError(f"reward.crash_penalty_mode: {self.crash_penalty_mode} needs crash_speed_penalty > 0")

    @property
    def shapes_progress(self) -> bool:
        """Whether a progress option differs from the default (they need ``progress_reward`` > 0)."""
        return self.progress_potential != "path" or self.progress_discount is not None

    def check_progress_reward(self, progress_reward: float) -> None:
        """Raise :class:`ConfigError` if a progress option is set while ``progress_reward`` is 0 (it would do
        nothing)."""
        if self.shapes_progress and progress_reward == 0:
            raise ConfigError(
                "reward.progress_potential and reward.progress_discount shape progress_reward: set it > 0"
            )

    def crash_cost(self, flat: float, crashes: int, impact_speeds: list[float]) -> float:
        """Reward lost for ``crashes`` new crashes at ``impact_speeds`` (m/s), with ``flat`` per crash."""
        if self.crash_penalty_mode == "flat":
            return flat * crashes
        cost = self.crash_speed_penalty * sum(impact_speeds)
        return cost + flat * crashes if self.crash_penalty_mode == "flat+speed" else cost


@dataclass
class RewardTerms:
    """One step's reward by term (``env.unwrapped.reward_terms`` after every step); the reward is their sum (up
    to rounding: the env adds the goal's checkpoints separately)."""

    time: float = 0.0
    """``−time_penalty × control_dt``."""
    crash: float = 0.0
    """Minus the crash penalties of the step's crashes (:meth:`RewardConfig.crash_cost`)."""
    checkpoints: float = 0.0
    """+1 per checkpoint passed (the goal pays the remaining ones)."""
    shaping: float = 0.0
    """``progress_reward × (d(s) − γ·d(s'))`` (γ = 1 without ``progress_discount``)."""
    stall: float = 0.0
    """``−stall_penalty`` when the episode ends at the stall limit."""

    @property
    def total(self) -> float:
        """The sum of the terms."""
        return self.time + self.crash + self.checkpoints + self.shaping + self.stall


__all__ = ["RewardConfig", "RewardTerms"]
