"""One step's reward by term (``env.unwrapped.reward_terms`` after every step).

The reward is the paper's (:class:`~demo_rl.envs.config.MazeEnvConfig`: checkpoints, ``time_penalty``, the
vehicle's :data:`~demo_rl.envs.config.CRASH_PENALTY`), plus the task's training devices set in the same place
(``progress_reward`` shaping, ``stall_penalty``). The reward options that measured progress through free space,
discounted the shaping or scaled the crash penalty with the impact speed were an experiment that did not ship
(``docs/experiments.md``); a config that still sets them is refused (:data:`REMOVED_REWARD_OPTIONS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

REMOVED_REWARD_OPTIONS: dict[str, Any] = {
    "progress_potential": "path",
    "progress_discount": None,
    "crash_penalty_mode": "flat",
    "crash_speed_penalty": 0.0,
}
"""The removed ``reward`` block's fields and their defaults (the paper's reward): a stored config whose block
holds only these values (every run before the removal) loads as it trained; any other value is refused."""

REMOVED_REWARD_MESSAGE = (
    "the reward options (progress_potential, progress_discount, crash_penalty_mode, crash_speed_penalty) were "
    "removed: the experiment did not ship (docs/experiments.md); delete the reward block"
)
"""What a config that still sets a reward option is told."""


@dataclass
class RewardTerms:
    """One step's reward by term (``env.unwrapped.reward_terms`` after every step); the reward is their sum (up
    to rounding: the env adds the goal's checkpoints separately)."""

    time: float = 0.0
    """``−time_penalty × control_dt``."""
    crash: float = 0.0
    """Minus the vehicle's crash penalty per crash of the step."""
    checkpoints: float = 0.0
    """+1 per checkpoint passed (the goal pays the remaining ones)."""
    shaping: float = 0.0
    """``progress_reward × (d(s) − d(s'))``, d the remaining planned path."""
    stall: float = 0.0
    """``−stall_penalty`` when the episode ends at the stall limit."""

    @property
    def total(self) -> float:
        """The sum of the terms."""
        return self.time + self.crash + self.checkpoints + self.shaping + self.stall


__all__ = ["REMOVED_REWARD_MESSAGE", "REMOVED_REWARD_OPTIONS", "RewardTerms"]
