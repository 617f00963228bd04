"""Commands sent to the recorder's loop by the page's controls, the shortcut keys and scripts.

viser callbacks and the key bridge never touch the env or the demo file: they put a :class:`Command` in the
loop's queue, and the loop applies it between two simulation steps.
"""

from __future__ import annotations

import dataclasses
from typing import Any

TOGGLE_RECORDING = "toggle_recording"
START_RECORDING = "start_recording"
STOP_RECORDING = "stop_recording"
DISCARD_EPISODE = "discard_episode"
END_EPISODE = "end_episode"
NEW_MAP = "new_map"
SET_MAP = "set_map"
SET_DIFFICULTY = "set_difficulty"
SET_PARTICIPANT = "set_participant"
SET_LIDAR = "set_lidar"
TAKE_CONTROL = "take_control"
TOGGLE_PAUSE = "toggle_pause"
SET_SPEED = "set_speed"
SET_GHOST = "set_ghost"
HAND_BACK = "hand_back"
CLIENT_CONNECTED = "client_connected"
CLIENT_DISCONNECTED = "client_disconnected"

CONTROL_COMMANDS = frozenset(
    {
        TOGGLE_RECORDING,
        START_RECORDING,
        STOP_RECORDING,
        DISCARD_EPISODE,
        END_EPISODE,
        NEW_MAP,
        SET_MAP,
        SET_DIFFICULTY,
        SET_PARTICIPANT,
        TOGGLE_PAUSE,
        SET_SPEED,
        SET_GHOST,
        HAND_BACK,
    }
)
"""Commands only the driving tab (or a script) may give; a watching tab's are refused."""

ALL_COMMANDS = CONTROL_COMMANDS | {SET_LIDAR, TAKE_CONTROL, CLIENT_CONNECTED, CLIENT_DISCONNECTED}


@dataclasses.dataclass(frozen=True)
class Command:
    """One request to the loop."""

    kind: str
    """One of :data:`ALL_COMMANDS`."""
    value: Any = None
    """The argument (a map label, a difficulty, a name, a flag, a viser client handle), if any."""
    client_id: int | None = None
    """The viser client that asked; ``None`` for scripts and the driver's shortcut keys (always allowed)."""

    def __post_init__(self) -> None:
        """Reject unknown kinds.

        Raises:
            ValueError: If ``kind`` is not a known command.
        """
        if self.kind not in ALL_COMMANDS:
            raise ValueError(f"unknown recorder command {self.kind!r}")
