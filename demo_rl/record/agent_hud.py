"""The HUD rows and page controls of an agent at the wheel (``watch`` and ``record --assist``).

:class:`AgentView` is the agent's part of a :class:`~demo_rl.record.panel.HudView`; :func:`agent_rows` renders
it as rows of the HUD table, with the action as bars (throttle and steering, or the drone's two axes).
:class:`WatchControls` are ``watch``'s widgets (pause, speed, ghost); ``record --assist`` adds one button, hand
back (T).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import viser

from demo_rl.record import commands as cmd
from demo_rl.record.commands import Command
from demo_rl.record.config import SPEEDS
from demo_rl.vehicles import VEHICLE_TABLE

WATCH_HELP = (
    "**Keys** (click the 3D view first): **Space** pause / resume · **N** next map (random maps; a fixed map "
    "restarts) · **X** or **Backspace** restart the episode. The agent drives; nothing is recorded. The ghost is "
    "another agent on the same map, in lockstep. Only the first tab controls the session."
)
ASSIST_HELP = (
    "**The agent drives.** Press a driving key (**W/↑**, **S/↓**, **A/←**, **D/→**) and you have the wheel at "
    "once; release every driving key for 1 s, or press **T**, and the agent takes it back. Every step records "
    "who drove and what the agent proposed. **R** start / stop recording · **E** end & keep the episode · **X** "
    "discard & restart it · **N** new map."
)
BAR_HALF = 8
"""Characters of each half of an action bar."""


def speed_label(speed: float) -> str:
    """``1×``, ``0.25×``, ... (the speed dropdown's options)."""
    return f"{speed:g}×"


SPEED_LABELS = {speed_label(s): s for s in SPEEDS}


def action_bar(value: float, half: int = BAR_HALF) -> str:
    """A signed bar for a value in [-1, 1]: filled from the centre to the left (negative) or right (positive), in
    code font (no ``|``: it would split the HUD's table cell)."""
    v = max(-1.0, min(1.0, float(value)))
    n = round(abs(v) * half)
    left = "·" * (half - n) + "■" * n if v < 0 else "·" * half
    right = "■" * n + "·" * (half - n) if v > 0 else "·" * half
    return f"`{left}┃{right}` {v:+.2f}"


AXES = {name: info.action_names for name, info in VEHICLE_TABLE.items()}
"""Names of the two action components per vehicle."""


@dataclasses.dataclass(frozen=True)
class AgentView:
    """The agent's part of the HUD, one snapshot per tick."""

    mode: str
    """``watch`` or ``assist``."""
    vehicle: str
    """``car`` or ``drone`` (names the action's axes)."""
    agent_label: str
    """The agent's name."""
    driver: str
    """Who has the wheel: ``agent`` or ``you``."""
    action: tuple[float, float]
    """The applied action of the last step."""
    proposal: tuple[float, float] | None
    """The agent's proposed action of the last step."""
    position: tuple[float, float]
    """The vehicle's position (m)."""
    speed_factor: float = 1.0
    """Playback speed (× real time)."""
    user_paused: bool = False
    """Paused from the page (space)."""
    reference: str = ""
    """The heuristic's time on this map (or that it is being computed)."""
    ghost: str | None = None
    """The ghost's agent and progress (``None``: no ghost)."""
    handback_in_s: float | None = None
    """Seconds before the agent takes the wheel back (the person holds no key)."""
    last_result: str = ""
    """How the last episode ended, against the heuristic."""


def agent_head(view: AgentView) -> str:
    """The HUD's heading in ``watch``."""
    if view.user_paused:
        return f"### ⏸ Paused — {view.agent_label} (space resumes)"
    return f"### ▶ Watching {view.agent_label} drive ({speed_label(view.speed_factor)})"


def agent_rows(view: AgentView) -> list[tuple[str, str]]:
    """The agent's rows of the HUD table."""
    rows: list[tuple[str, str]] = []
    if view.mode == "assist":
        if view.driver == "you":
            wait = f", the agent takes back in {view.handback_in_s:.1f} s" if view.handback_in_s is not None else ""
            rows.append(("Driving", f"**YOU**{wait} (T hands back)"))
        else:
            rows.append(("Driving", f"agent {view.agent_label} (a driving key takes over)"))
    first, second = AXES.get(view.vehicle, ("Action 0", "Action 1"))
    rows += [(first, action_bar(view.action[0])), (second, action_bar(view.action[1]))]
    if view.mode == "assist" and view.proposal is not None and view.driver == "you":
        rows.append(("Agent proposes", f"{view.proposal[0]:+.2f}, {view.proposal[1]:+.2f}"))
    rows.append(("Position", f"{view.position[0]:.1f}, {view.position[1]:.1f} m"))
    if view.reference:
        rows.append(("Heuristic here", view.reference))
    if view.ghost is not None:
        rows.append(("Ghost", view.ghost))
    if view.last_result and view.mode == "assist":  # watch says it in the HUD's "Last:" line
        rows.append(("Last episode", view.last_result))
    return rows


class WatchControls:
    """``watch``'s widgets in one tab's panel: pause, speed, ghost."""

    def __init__(self, gui: Any, submit: Callable[[Command], None], speed: float, ghost: bool | None) -> None:
        """Add the widgets.

        Args:
            gui: The tab's ``client.gui``.
            submit: Puts a command in the loop's queue.
            speed: The initial playback speed.
            ghost: Whether the ghost is shown (``None``: the session has no ghost, no checkbox).
        """
        self.pause_button: Any = gui.add_button("Pause (space)", color="orange", order=2)
        self.speed_dropdown: Any = gui.add_dropdown(
            "Speed", tuple(SPEED_LABELS), initial_value=speed_label(speed), order=2.2
        )
        self.ghost_checkbox: Any = (
            gui.add_checkbox("Show the ghost", initial_value=ghost, order=2.4) if ghost is not None else None
        )
        self._paused: bool | None = None

        def clicked(event: viser.GuiEvent[Any]) -> None:
            if event.client_id is not None:
                submit(Command(cmd.TOGGLE_PAUSE, client_id=event.client_id))

        def speed_changed(event: viser.GuiEvent[Any]) -> None:
            value = SPEED_LABELS.get(str(event.target.value))
            if event.client_id is not None and value is not None:
                submit(Command(cmd.SET_SPEED, value, client_id=event.client_id))

        def ghost_changed(event: viser.GuiEvent[Any]) -> None:
            if event.client_id is not None:
                submit(Command(cmd.SET_GHOST, bool(event.target.value), client_id=event.client_id))

        self.pause_button.on_click(clicked)
        self.speed_dropdown.on_update(speed_changed)
        if self.ghost_checkbox is not None:
            self.ghost_checkbox.on_update(ghost_changed)

    @property
    def controls(self) -> tuple[Any, ...]:
        """The widgets only the controlling tab may use."""
        extra = (self.ghost_checkbox,) if self.ghost_checkbox is not None else ()
        return (self.pause_button, self.speed_dropdown, *extra)

    def update(self, paused: bool, speed: float | None = None, ghost: bool | None = None) -> None:
        """Show the session's state (``speed`` and ``ghost`` for watching tabs only, so the controller's own
        edits are never overwritten)."""
        if paused != self._paused:
            self.pause_button.label = "Resume (space)" if paused else "Pause (space)"
            self.pause_button.color = "green" if paused else "orange"
            self._paused = paused
        if speed is not None:
            self.speed_dropdown.value = speed_label(speed)
        if ghost is not None and self.ghost_checkbox is not None:
            self.ghost_checkbox.value = ghost


__all__ = ["ASSIST_HELP", "WATCH_HELP", "AgentView", "WatchControls", "action_bar", "agent_rows", "speed_label"]
