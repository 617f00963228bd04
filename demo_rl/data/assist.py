"""Assisted driving in demo files (schema version 2): who drove each step, and what the agent proposed.

``demo-rl record --assist MODEL`` lets an agent drive while the person may take the wheel at any moment. Such
a file's metadata says ``assisted``, and every episode holds, besides the applied ``actions``:

* ``interventions`` ``(T,)`` uint8: 1 where the person drove (the applied action is the keys'), 0 where the
  agent did;
* ``agent_actions`` ``(T, A)``: the agent's proposed action at every step, also while the person drove.

This module checks those per step (for the writer) and per episode (for the reader), and counts them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from demo_rl.errors import DemoFileError
from demo_rl.text import plural

if TYPE_CHECKING:
    from demo_rl.data.episode import Episode
    from demo_rl.data.schema import DemoMetadata

TOLERANCE = 1e-6
"""How far (absolute) an agent action may lie outside the action space (as for the applied actions)."""


def assist_step(meta: DemoMetadata, intervention: Any, agent_action: Any, t: int) -> tuple[int, np.ndarray] | None:
    """Check one step's assistance values against the metadata.

    Args:
        meta: The file's metadata.
        intervention: Who drove (truthy: the person); ``None`` for a file without assistance.
        agent_action: The agent's proposed action; ``None`` for a file without assistance.
        t: The step's index, for messages.

    Returns:
        ``(intervention 0/1, agent action)`` for an assisted file, ``None`` otherwise.

    Raises:
        DemoFileError: A value missing in an assisted file or given in another, or an agent action of the wrong
            shape, not finite or outside the action space.
    """
    given = intervention is not None or agent_action is not None
    if not meta.assisted:
        if given:
            raise DemoFileError(f"step {t}: intervention / agent action given, but the file is not assisted")
        return None
    if intervention is None or agent_action is None:
        raise DemoFileError(f"step {t}: an assisted file needs the intervention flag and the agent action")
    space = meta.action_space
    act = np.array(agent_action, dtype=space.dtype, copy=True)
    if act.shape != space.shape:
        raise DemoFileError(f"step {t}: agent action has shape {act.shape}, expected {space.shape}")
    if not np.all(np.isfinite(act)):
        raise DemoFileError(f"step {t}: agent action {act.tolist()} contains NaN or inf")
    if np.any(act < space.low - TOLERANCE) or np.any(act > space.high + TOLERANCE):
        raise DemoFileError(f"step {t}: agent action {act.tolist()} is outside the action space")
    return int(bool(intervention)), act


def assist_problem(ep: Episode, meta: DemoMetadata) -> str | None:
    """A one-line description of the first problem of an episode's assistance datasets, or ``None``."""
    have = (ep.interventions is not None, ep.agent_actions is not None)
    if not meta.assisted:
        return "has interventions or agent actions, but the file is not assisted" if any(have) else None
    if not all(have):
        return "an assisted episode needs both 'interventions' and 'agent_actions'"
    assert ep.interventions is not None and ep.agent_actions is not None
    steps = len(ep.actions)
    flags = np.asarray(ep.interventions)
    if flags.shape != (steps,):
        return f"interventions have shape {flags.shape}, expected ({steps},)"
    if not np.isin(flags, (0, 1)).all():
        return "interventions must be 0 or 1"
    agent = np.asarray(ep.agent_actions)
    if agent.shape != ep.actions.shape:
        return f"agent_actions have shape {agent.shape}, expected {ep.actions.shape}"
    if not np.isfinite(agent).all():
        return "agent_actions contain NaN or inf"
    space = meta.action_space
    if np.any(agent < space.low - TOLERANCE) or np.any(agent > space.high + TOLERANCE):
        return "agent_actions lie outside the action space"
    return None


@dataclass(frozen=True)
class InterventionCounts:
    """How much a person drove in assisted episodes."""

    episodes: int
    """Assisted episodes."""
    episodes_with: int
    """Of which the person drove at least one step."""
    steps: int
    """Steps of the assisted episodes."""
    intervention_steps: int
    """Steps the person drove."""
    takeovers: int
    """Times the person took the wheel (runs of intervention steps)."""

    def describe(self) -> str:
        """One line for ``demos info``."""
        share = f" ({100 * self.intervention_steps / self.steps:.1f} %)" if self.steps else ""
        return (
            f"interventions: {self.intervention_steps} of {self.steps} steps{share} driven by the person, "
            f"{plural(self.takeovers, 'takeover')}, in {self.episodes_with} of {self.episodes} episodes"
        )


def flag_runs(flags: np.ndarray) -> int:
    """The number of runs of 1s in a 0/1 vector: the times the person took the wheel (``interventions``), the
    perturbations of a perturbed episode (``perturbed``)."""
    f = np.asarray(flags, dtype=np.int8).reshape(-1)
    return int(np.count_nonzero(np.diff(np.concatenate([[0], f])) == 1))


def count_interventions(episodes: Any) -> InterventionCounts:
    """Count the interventions of the assisted episodes among ``episodes`` (others are ignored)."""
    assisted = [ep for ep in episodes if ep.interventions is not None]
    return InterventionCounts(
        episodes=len(assisted),
        episodes_with=sum(bool(np.any(ep.interventions)) for ep in assisted),
        steps=sum(ep.num_steps for ep in assisted),
        intervention_steps=sum(int(np.sum(ep.interventions)) for ep in assisted),
        takeovers=sum(flag_runs(ep.interventions) for ep in assisted),
    )


__all__ = ["InterventionCounts", "assist_problem", "assist_step", "count_interventions", "flag_runs"]
