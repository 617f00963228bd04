"""Who drives in the recording page: the keyboard (``record``), an agent (``watch``), or both (``record --assist``).

Every step the session's loop asks its :class:`Pilot` for a :class:`Decision`: the action to apply, the agent's
proposed action, and whether the person drove. :class:`AssistPilot` implements the hand-over of ``record
--assist``: the agent drives; the step a driving key is held, the person has the wheel (``intervention`` 1, the
applied action is the keys'); once every driving key has been released for ``handback_steps`` steps (1 s), or
T is pressed, the agent takes it back. While the person has the wheel with no key held, the applied action is
the keys' (none: coast).

:class:`NullWriter` stands in for the demo file of a ``watch`` session, which records nothing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from demo_rl.keymap import DRIVE_CODES, SHORTCUTS, keys_to_action
from demo_rl.record import commands as cmd

WATCH_SHORTCUTS: Mapping[str, str] = {
    "Space": cmd.TOGGLE_PAUSE,
    "KeyN": cmd.NEW_MAP,
    "KeyX": cmd.DISCARD_EPISODE,
    "Backspace": cmd.DISCARD_EPISODE,
}
"""``watch``'s shortcut keys: pause, next map, restart the episode."""
ASSIST_SHORTCUTS: Mapping[str, str] = {**SHORTCUTS, "KeyT": cmd.HAND_BACK}
"""``record --assist``'s shortcut keys: the recorder's, and T to hand the wheel back to the agent."""


@dataclasses.dataclass(frozen=True)
class Decision:
    """What one step applies."""

    action: npt.NDArray[np.float32]
    """The action passed to ``env.step``."""
    proposal: npt.NDArray[np.float32] | None
    """The agent's proposed action (``None`` when only the keyboard drives)."""
    intervention: bool
    """Whether the person drove this step."""


class Pilot:
    """The keyboard alone (``record``): the held keys' action, every step."""

    label = "you"
    """Who drives, for the HUD."""
    agent_label: str | None = None
    """The agent's name (``None``: no agent)."""

    def reset(self, env: Any) -> None:
        """Start an episode (after every ``env.reset``)."""

    def decide(self, obs: Any, keys: frozenset[str], env: Any, vehicle: str) -> Decision:
        """The action of one step.

        Args:
            obs: The observation the action responds to.
            keys: The driving tab's held keys.
            env: The env (the heuristic agents read it).
            vehicle: ``car`` or ``drone``.

        Returns:
            The step's decision.
        """
        return Decision(keys_to_action(keys, vehicle), None, True)

    def hand_back(self, keys: frozenset[str]) -> bool:
        """Give the wheel to the agent now (T); whether anything changed."""
        return False

    @property
    def person_drives(self) -> bool:
        """Whether the person has the wheel."""
        return True

    def handback_in_s(self, dt: float) -> float | None:
        """Seconds until the agent takes the wheel back (``None``: not counting down)."""
        return None


class AgentPilot(Pilot):
    """An agent alone (``watch``): its action, every step."""

    label = "agent"

    def __init__(self, agent: Any, agent_label: str) -> None:
        """Drive with ``agent``.

        Args:
            agent: Anything with ``reset(env)`` and ``act(obs, env)`` (:func:`demo_rl.agents.load_agent`).
            agent_label: Its name, for the HUD.
        """
        self.agent = agent
        self.agent_label = agent_label

    def reset(self, env: Any) -> None:
        """Start the agent on the new episode."""
        self.agent.reset(env)

    def propose(self, obs: Any, env: Any) -> npt.NDArray[np.float32]:
        """The agent's action for ``obs``, clipped to [-1, 1]."""
        return np.clip(np.asarray(self.agent.act(obs, env), dtype=np.float32).reshape(-1), -1.0, 1.0)

    def decide(self, obs: Any, keys: frozenset[str], env: Any, vehicle: str) -> Decision:
        """The agent's action."""
        action = self.propose(obs, env)
        return Decision(action, action, False)

    @property
    def person_drives(self) -> bool:
        """Never."""
        return False


class AssistPilot(AgentPilot):
    """The agent drives; the person takes the wheel with any driving key (``record --assist``)."""

    def __init__(self, agent: Any, agent_label: str, handback_steps: int) -> None:
        """Drive with ``agent`` until the person presses a driving key.

        Args:
            agent: The agent.
            agent_label: Its name.
            handback_steps: Steps without a driving key after which the agent takes the wheel back.
        """
        super().__init__(agent, agent_label)
        self.handback_steps = max(1, int(handback_steps))
        self._human = False
        self._idle = 0
        self._ignored: frozenset[str] = frozenset()

    @property
    def label(self) -> str:  # type: ignore[override]
        """``you`` while the person has the wheel, else ``agent``."""
        return "you" if self._human else "agent"

    @property
    def person_drives(self) -> bool:
        """Whether the person has the wheel."""
        return self._human

    def reset(self, env: Any) -> None:
        """A new episode starts with the agent at the wheel."""
        super().reset(env)
        self._human = False
        self._idle = 0

    def decide(self, obs: Any, keys: frozenset[str], env: Any, vehicle: str) -> Decision:
        """The person's keys if they hold one (or still have the wheel), else the agent's action."""
        proposal = self.propose(obs, env)
        self._ignored &= keys  # a key held through T counts again once released and pressed anew
        driving = (keys & DRIVE_CODES) - self._ignored
        if driving:
            self._human, self._idle = True, 0
        elif self._human:
            self._idle += 1
            if self._idle > self.handback_steps:
                self._human = False
        if not self._human:
            return Decision(proposal, proposal, False)
        return Decision(keys_to_action(driving, vehicle), proposal, True)

    def hand_back(self, keys: frozenset[str]) -> bool:
        """Give the wheel back now; keys still held are ignored until released."""
        changed = self._human
        self._human, self._idle = False, 0
        self._ignored = frozenset(keys)
        return changed

    def handback_in_s(self, dt: float) -> float | None:
        """Seconds left before the agent takes the wheel back, while the person holds no key."""
        if not self._human or self._idle == 0:
            return None
        return max(0.0, (self.handback_steps - self._idle + 1) * dt)


class NullWriter:
    """The demo file of a session that records nothing (``watch``): never in an episode, nothing written."""

    in_episode = False
    episode_steps = 0
    episodes_written = 0

    def begin_episode(self, *args: Any, **kwargs: Any) -> None:
        """Nothing to begin (the session never records)."""

    def add_step(self, *args: Any, **kwargs: Any) -> None:
        """Never called: the session never records.

        Raises:
            RuntimeError: Always.
        """
        raise RuntimeError("a watch session records nothing")

    def end_episode(self, **kwargs: Any) -> int:
        """Never called: the session never records.

        Raises:
            RuntimeError: Always.
        """
        raise RuntimeError("a watch session records nothing")

    def discard_episode(self) -> bool:
        """Nothing to discard."""
        return False

    def close(self) -> None:
        """Nothing to close."""


__all__ = ["ASSIST_SHORTCUTS", "WATCH_SHORTCUTS", "AgentPilot", "AssistPilot", "Decision", "NullWriter", "Pilot"]
