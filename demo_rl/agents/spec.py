"""The evaluation spec: which episodes an evaluation runs (maps, seeds, time limit, stall rule).

Every evaluation of demo-rl — ``demo-rl evaluate``, the ablation cells, fine-tuning's learning curves, DAgger's
validation maps, pretraining's named maps, the benchmarks — is an :class:`EvaluationSpec` run by
:func:`demo_rl.agents.evaluator.run_spec`. Seeds are absolute. Named map ``m`` runs its episode ``j`` with reset
seed ``seed + j``; random map ``i`` comes from one of two protocols, both kept because committed results depend
on them:

* ``random_draw="map-seed"`` (``demo-rl evaluate``, DAgger's validation): map ``i`` is
  ``generate_map(seed + i, difficulty)``; its episode ``j`` is reset with seed ``seed + i + j``;
* ``random_draw="reset-seed"`` (ablations, learning curves, the committed held-out figures: 100 maps at
  difficulty 1.0 from seed 20,000,000): the env draws map ``i`` at its reset with seed ``seed + i``, as training
  draws its maps; one episode per map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from demo_rl.errors import ConfigError

HELD_OUT_SEED = 20_000_000
"""First seed of the held-out maps of ablations, learning curves and DAgger's validation (training seeds stay
below 10,000,000)."""
TIME_LIMIT_S = 150.0
"""Evaluation episodes end as not finished after this many simulated seconds (the competition's DNF)."""

RandomDraw = Literal["map-seed", "reset-seed"]


@dataclass(frozen=True)
class EvaluationSpec:
    """Which episodes an evaluation runs."""

    maps: tuple[str, ...] = ()
    """Named maps: built-in letters or map JSON files."""
    random_maps: int = 0
    """How many random maps at ``difficulty``."""
    difficulty: float = 1.0
    """Difficulty of the random maps, in [0, 1]."""
    seed: int = HELD_OUT_SEED
    """The first seed (absolute): of the named maps' episodes and of the random maps (see the module)."""
    random_draw: RandomDraw = "map-seed"
    """How random map ``i`` comes from ``seed + i``: generated from it (``map-seed``) or drawn by the env at its
    reset with it (``reset-seed``)."""
    episodes: int = 1
    """Episodes per map (``reset-seed``: 1, the seed is the map)."""
    time_limit_s: float = TIME_LIMIT_S
    """Episode limit in simulated seconds."""
    stall_s: float = 0.0
    """Stall rule: an episode with no new checkpoint for this many simulated seconds ends as not finished
    (0: off, the default of ``demo-rl evaluate``). A report that uses it names it."""
    serpentine_fraction: float = 0.0
    """Share of the random maps that are serpentines (``GeneratorConfig.serpentine_fraction``)."""
    unexpected_obstacles: int = 0
    """Obstacles dropped on the planned path at every reset (placed by the reset seed)."""

    def __post_init__(self) -> None:
        if self.random_draw not in ("map-seed", "reset-seed"):
            raise ConfigError(f"random_draw must be 'map-seed' or 'reset-seed', got {self.random_draw!r}")
        if self.episodes < 1:
            raise ConfigError(f"episodes must be at least 1, got {self.episodes}")
        if self.random_draw == "reset-seed" and self.episodes != 1:
            raise ConfigError("random_draw 'reset-seed' runs one episode per map (the reset seed draws the map)")
        if self.random_maps < 0:
            raise ConfigError(f"the number of random maps must be ≥ 0, got {self.random_maps}")
        if not (0.0 <= self.difficulty <= 1.0):
            raise ConfigError(f"difficulty must be in [0, 1], got {self.difficulty}")
        if not (0.0 <= self.serpentine_fraction <= 1.0):
            raise ConfigError(f"the serpentine fraction must be in [0, 1], got {self.serpentine_fraction}")
        if self.unexpected_obstacles < 0:
            raise ConfigError(f"unexpected obstacles must be ≥ 0, got {self.unexpected_obstacles}")
        if self.seed < 0:
            raise ConfigError(f"seed must be ≥ 0, got {self.seed}")
        if not self.time_limit_s > 0:
            raise ConfigError(f"the episode time limit must be positive, got {self.time_limit_s}")
        if self.stall_s < 0:
            raise ConfigError(f"the stall rule's seconds must be ≥ 0 (0: off), got {self.stall_s}")
        if not self.maps and self.random_maps == 0:
            raise ConfigError("no maps to evaluate on (give maps or a number of random maps)")

    def describe(self) -> str:
        """One line for reports: the maps, the seeds and the rules."""
        parts = []
        if self.maps:
            parts.append(f"maps {', '.join(self.maps)}")
        if self.random_maps:
            how = "generated from" if self.random_draw == "map-seed" else "drawn at reset from"
            parts.append(f"{self.random_maps} random maps at difficulty {self.difficulty:g} {how} seed {self.seed}")
        rules = f"limit {self.time_limit_s:g} s"
        if self.stall_s:
            rules += f", stall rule {self.stall_s:g} s without a checkpoint"
        return "; ".join(parts) + f" ({rules})"
