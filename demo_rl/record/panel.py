"""The recording page's side panel: one per browser tab, with the HUD, the controls and the tab's role.

Each viser client gets its own :class:`ClientPanel` (built by the loop thread when the tab connects), so a
watching tab shows "watching" and has its controls disabled while the driving tab controls the session. The
widgets' callbacks only submit :class:`~demo_rl.record.commands.Command` objects; the loop applies them and
calls :meth:`ClientPanel.update` every tick with a :class:`HudView`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import viser

from demo_rl.record import commands as cmd
from demo_rl.record.agent_hud import ASSIST_HELP, WATCH_HELP, AgentView, WatchControls, agent_head, agent_rows
from demo_rl.record.commands import Command
from demo_rl.record.keyproto import Role

KEY_HELP = (
    "**Keys** (click the 3D view first): **W/↑** throttle · **S/↓** brake/reverse · **A/←**, **D/→** steer "
    "(drone: the four directions) · **R** start recording; **R** again stops it and keeps the episode in "
    "progress, saved as not finished · **E** end the episode, keep it as not finished and start the next one · "
    "**X** or **Backspace** discard the episode in progress and restart it · **N** new map (random maps; a "
    "fixed map restarts; the episode in progress is discarded). An episode that reaches the goal, or the 150 s "
    "limit, is saved by itself. Not finished = success false, last step truncated."
)
RECORD_COLOR = "red"
"""The start-recording button's colour."""
STOP_COLOR = "orange"
"""The stop-recording button's colour while recording: clearly active (viser's grey looks disabled)."""


@dataclasses.dataclass(frozen=True)
class HudView:
    """What the HUD shows, one snapshot per tick."""

    recording: bool
    """Whether episodes are being written."""
    paused: bool
    """No tab drives, so the simulation is paused."""
    speed: float
    """Vehicle speed (m/s)."""
    time_s: float
    """Simulated time of the episode (s)."""
    checkpoints_passed: int
    """Checkpoints passed so far."""
    checkpoints_total: int
    """Checkpoints of the episode."""
    collisions: int
    """Crashes so far."""
    saved_session: int
    """Episodes written in this session."""
    saved_file: int
    """Episodes in the file."""
    map_label: str
    """The map shown (built-in name, file name or random map name)."""
    difficulty: float | None
    """Difficulty of the random map, ``None`` for a fixed map."""
    participant: str
    """Name stored with the next episode."""
    loop_hz: float
    """Achieved loop rate (Hz)."""
    max_episodes: int | None = None
    """The session's episode limit, if any."""
    time_left_s: float | None = None
    """Wall seconds left before the session's time limit, if any."""
    finished: str | None = None
    """Why the session ended; ``None`` while it runs."""
    episode_steps: int = 0
    """Steps of the current episode."""
    episode_seed: int | None = None
    """The ``reset`` seed of the current episode."""
    driver_client_id: int | None = None
    """The viser client id of the driving tab, ``None`` if no tab drives."""
    message: str = ""
    """What became of the last episode saved, kept, discarded or dropped (empty until then)."""
    agent: AgentView | None = None
    """The agent at the wheel (``watch``, ``record --assist``); ``None`` when the keyboard alone drives."""
    perturb_level: float = 0.0
    """The session's perturb level (``record --perturb``); 0: the applied action is always the keys'."""
    perturbing: bool = False
    """Whether the last step's applied action was perturbed away from the keys'."""


def format_role(role: Role | str, mode: str = "record") -> str:
    """The one-line role banner of a tab (markdown); ``watch``: the agent drives, the tab only controls."""
    if mode == "watch":
        if role == "driver":
            return "● The agent drives; **this tab controls** it (pause, speed, next map)"
        if role == "watcher":
            return "○ **Watching**: another tab controls the agent (*Control from this tab* takes over)"
        return "… connecting the keyboard"
    if role == "driver":
        return "● **You drive** from this tab"
    if role == "watcher":
        return "○ **Watching**: another tab drives (*Drive from this tab* takes over)"
    return "… connecting the keyboard"


PERTURBING = "⚡ PERTURBING"
"""The HUD's mark while ``record --perturb`` applies a perturbed action (the car is pushed off your keys)."""


def format_hud(view: HudView) -> str:
    """The HUD as markdown."""
    watching = view.agent is not None and view.agent.mode == "watch"
    if view.finished is not None:
        head = f"### ■ Session ended ({view.finished})"
    elif view.agent is not None and watching:
        head = agent_head(view.agent)
    elif view.recording:
        head = "### ● REC — recording"
    else:
        head = "### ○ Not recording"
    if view.paused and view.finished is None:
        head += " · paused, no tab open" if watching else " · paused, no tab drives"
    if view.perturbing and view.finished is None:
        head += f" · {PERTURBING}"
    saved = f"{view.saved_session}" + (f" / {view.max_episodes}" if view.max_episodes else "")
    map_text = view.map_label + (f" (difficulty {view.difficulty:.2f})" if view.difficulty is not None else "")
    rows = [
        ("Speed", f"{view.speed:5.1f} m/s"),
        ("Time", f"{view.time_s:5.1f} s"),
        ("Checkpoints", f"{view.checkpoints_passed} / {view.checkpoints_total}"),
        ("Collisions", f"{view.collisions}"),
        ("Saved this session", saved),
        ("Episodes in file", f"{view.saved_file}"),
        ("Map", map_text),
        ("Participant", view.participant or "—"),
        ("Loop", f"{view.loop_hz:.1f} Hz"),
    ]
    if watching:
        rows = [r for r in rows if r[0] not in ("Saved this session", "Episodes in file", "Participant")]
    if view.agent is not None:
        rows[4:4] = agent_rows(view.agent)
    if view.perturb_level > 0:
        rows.append(("Perturb", f"level {view.perturb_level:g}" + (f" · **{PERTURBING}**" if view.perturbing else "")))
    if view.time_left_s is not None:
        rows.append(("Time left", f"{max(0.0, view.time_left_s):.0f} s"))
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    note = f"**Last:** {_escape(view.message)}\n\n" if view.message else ""
    return f"{head}\n\n{note}| | |\n|:--|--:|\n{table}\n"


def _escape(text: str) -> str:
    """``text`` with markdown's special characters escaped."""
    return "".join("\\" + ch if ch in "\\`*_[]<>#|" else ch for ch in text)


@dataclasses.dataclass(frozen=True)
class PanelSettings:
    """The session settings every panel shows (the driver's edits, echoed to the watchers)."""

    map_label: str
    difficulty: float
    participant: str
    show_lidar: bool
    speed: float = 1.0
    ghost: bool | None = None


class ClientPanel:
    """The side panel of one browser tab."""

    def __init__(
        self,
        client: viser.ClientHandle,
        submit: Callable[[Command], None],
        map_labels: Sequence[str],
        settings: PanelSettings,
        mode: str = "record",
    ) -> None:
        """Build the panel in the tab's GUI.

        Args:
            client: The tab's viser client.
            submit: Puts a command in the loop's queue (thread-safe).
            map_labels: Choices of the map dropdown.
            settings: Initial values of the inputs.
            mode: ``record``, ``assist`` (adds hand back) or ``watch`` (no recording controls; pause, speed,
                ghost instead).
        """
        self.client = client
        self.client_id = client.client_id
        self._submit = submit
        self._role: str | None = None
        self._recording: bool | None = None
        self._finished = False
        self._hud_text = ""
        # viser's handles are typed with asymmetric properties mypy cannot assign to: keep them as Any.
        gui: Any = client.gui
        self._mode = mode
        self.role_md: Any = gui.add_markdown(format_role("offline", mode), order=0)
        self.hud_md: Any = gui.add_markdown("", order=1)
        self.record_button: Any = gui.add_button("Start recording (R)", color=RECORD_COLOR, icon=None, order=2)
        self.end_button: Any = gui.add_button("End & keep episode (E)", color="teal", order=2.5)
        self.discard_button: Any = gui.add_button("Discard & restart episode (X)", order=3)
        self.take_button: Any = gui.add_button("Drive from this tab", color="blue", order=4, visible=False)
        with gui.add_folder("Task", order=5):
            self.map_dropdown: Any = gui.add_dropdown("Map", tuple(map_labels), initial_value=settings.map_label)
            self.difficulty_slider: Any = gui.add_slider(
                "Difficulty", min=0.0, max=1.0, step=0.05, initial_value=settings.difficulty
            )
            self.new_map_button: Any = gui.add_button("New map (N)")
        with gui.add_folder("Session", order=6):
            self.participant_text: Any = gui.add_text("Participant", initial_value=settings.participant)
            self.lidar_checkbox: Any = gui.add_checkbox("Show lidar", initial_value=settings.show_lidar)
        self.help_md: Any = gui.add_markdown({"watch": WATCH_HELP, "assist": ASSIST_HELP}.get(mode, KEY_HELP), order=7)
        self.watch: WatchControls | None = None
        self.hand_back_button: Any = None
        extra: tuple[Any, ...] = ()
        if mode == "watch":
            for control in (self.record_button, self.end_button, self.participant_text):
                control.visible = False
            self.discard_button.label = "Restart episode (X)"
            self.take_button.label = "Control from this tab"
            self.new_map_button.label = "Next map (N)"
            self.watch = WatchControls(gui, submit, settings.speed, settings.ghost)
            extra = self.watch.controls
        elif mode == "assist":
            self.hand_back_button = gui.add_button("Hand back to the agent (T)", color="violet", order=1.5)
            extra = (self.hand_back_button,)
        self._controls: tuple[Any, ...] = (
            *extra,
            self.record_button,
            self.end_button,
            self.discard_button,
            self.map_dropdown,
            self.difficulty_slider,
            self.new_map_button,
            self.participant_text,
        )
        self._wire()

    def _wire(self) -> None:
        def on_click(kind: str) -> Callable[[viser.GuiEvent[Any]], None]:
            def callback(event: viser.GuiEvent[Any]) -> None:
                if event.client_id is not None:
                    self._submit(Command(kind, client_id=event.client_id))

            return callback

        def on_value(kind: str) -> Callable[[viser.GuiEvent[Any]], None]:
            def callback(event: viser.GuiEvent[Any]) -> None:
                if event.client_id is not None:  # None: set from Python (an echo of the loop's own update)
                    self._submit(Command(kind, event.target.value, client_id=event.client_id))

            return callback

        self.record_button.on_click(on_click(cmd.TOGGLE_RECORDING))
        self.end_button.on_click(on_click(cmd.END_EPISODE))
        self.discard_button.on_click(on_click(cmd.DISCARD_EPISODE))
        self.new_map_button.on_click(on_click(cmd.NEW_MAP))
        self.take_button.on_click(on_click(cmd.TAKE_CONTROL))
        if self.hand_back_button is not None:
            self.hand_back_button.on_click(on_click(cmd.HAND_BACK))
        self.map_dropdown.on_update(on_value(cmd.SET_MAP))
        self.difficulty_slider.on_update(on_value(cmd.SET_DIFFICULTY))
        self.participant_text.on_update(on_value(cmd.SET_PARTICIPANT))
        self.lidar_checkbox.on_update(on_value(cmd.SET_LIDAR))

    def update(self, view: HudView, role: Role | str, settings: PanelSettings | None = None) -> None:
        """Refresh the HUD, the role banner and the enabled state of the controls (loop thread).

        Args:
            view: The session's state.
            role: This tab's role.
            settings: When given, shown in the inputs (pass it to watching tabs only, so that the driver's
                own typing is never overwritten).
        """
        text = format_hud(view)
        if text != self._hud_text:
            self.hud_md.content = text
            self._hud_text = text
        finished = view.finished is not None
        if role != self._role or finished != self._finished:
            ended = "Session ended; close this tab." if self._mode == "watch" else "Recording finished; close this tab."
            self.role_md.content = format_role(role, self._mode) if not finished else ended
            locked = role != "driver" or finished
            for control in self._controls:
                control.disabled = locked
            self.take_button.visible = role == "watcher" and not finished
            self._role, self._finished = str(role), finished
        if view.recording != self._recording:
            self.record_button.label = "Stop recording, keep episode (R)" if view.recording else "Start recording (R)"
            self.record_button.color = STOP_COLOR if view.recording else RECORD_COLOR
            self._recording = view.recording
        if self.watch is not None:
            self.watch.update(
                view.agent is not None and view.agent.user_paused,
                settings.speed if settings is not None else None,
                settings.ghost if settings is not None else None,
            )
        if settings is not None:
            self.map_dropdown.value = settings.map_label
            self.difficulty_slider.value = settings.difficulty
            self.participant_text.value = settings.participant

    def set_lidar(self, value: bool) -> None:
        """Show the lidar checkbox's shared value."""
        self.lidar_checkbox.value = value
