"""The session's parts for an agent at the wheel (``watch``, ``record --assist``), mixed into
:class:`~demo_rl.record.session.Session`: the page's agent commands, the HUD's agent view, episode results
against the heuristic.
"""

from __future__ import annotations

import contextlib
from typing import Any

from demo_rl.record import commands as cmd
from demo_rl.record.agent_hud import AgentView
from demo_rl.record.config import SPEEDS, RecorderConfig
from demo_rl.record.ghost import Ghost, Reference, ReferenceTimes
from demo_rl.record.keybridge import KeyBridge
from demo_rl.record.pilot import Decision, Pilot


def compare(time_s: float, success: bool, ref: Reference | None) -> str:
    """``21.3 s (heuristic 19.5 s, +1.8 s)``: an episode's time against the heuristic's on its map."""
    own = f"{time_s:.1f} s" if success else f"not finished ({time_s:.1f} s)"
    if ref is None:
        return f"{own} (heuristic: still computing)"
    if not ref.success:
        return f"{own} (the heuristic did not finish this map)"
    delta = f", {time_s - ref.time_s:+.1f} s" if success else ""
    return f"{own} (heuristic {ref.time_s:.1f} s{delta})"


class AgentDriving:
    """What the session does for an agent (a mixin: :class:`Session` provides the state)."""

    config: RecorderConfig
    bridge: KeyBridge
    u: Any
    pilot: Pilot
    ghost: Ghost | None
    reference: ReferenceTimes | None
    user_paused: bool
    speed: float
    _seed: int
    _info: dict[str, Any]
    _last: Decision | None
    _result: str
    _message: str
    episodes_driven: int
    _pending_result: tuple[float, bool, Any] | None = None
    """The last episode's time, success and map key while its heuristic time was still being computed."""

    def _event(self, text: str) -> None: ...  # provided by Session

    def _reference(self) -> Reference | None:
        if self.reference is None:
            return None
        return self.reference.get(ReferenceTimes.key(self.u, self._seed))

    def _episode_result(self, info: dict[str, Any]) -> None:
        """Say how an agent's episode ended, against the heuristic (``watch``: also an event)."""
        if self.pilot.agent_label is None:
            return
        self.episodes_driven += 1
        time_s, success, ref = float(info["time_s"]), bool(info["success"]), self._reference()
        self._result = compare(time_s, success, ref)
        self._pending_result = None
        if ref is None and self.reference is not None:
            self._pending_result = (time_s, success, ReferenceTimes.key(self.u, self._seed))
        if self.config.mode == "watch":
            self._event(f"{self.pilot.agent_label}: {self._result}")

    def _refresh_result(self) -> None:
        """Once the heuristic's time of the last episode is known, put it in the result line (and in the HUD's
        message if that still shows the line with "still computing")."""
        pending = self._pending_result
        if pending is None or self.reference is None:
            return
        ref = self.reference.get(pending[2])
        if ref is None:
            return
        self._pending_result = None
        old = f"{self.pilot.agent_label}: {self._result}"
        self._result = compare(pending[0], pending[1], ref)
        if self.config.mode == "watch" and self._message == old:
            self._event(f"{self.pilot.agent_label}: {self._result}")

    def _apply_agent_command(self, kind: str, value: Any) -> None:
        """Pause, playback speed, ghost shown or not, hand back (T)."""
        if kind == cmd.TOGGLE_PAUSE and self.config.mode == "watch":
            self.user_paused = not self.user_paused
        elif kind == cmd.SET_SPEED and self.config.mode == "watch":
            with contextlib.suppress(TypeError, ValueError):
                if float(value) in SPEEDS:
                    self.speed = float(value)
        elif kind == cmd.SET_GHOST and self.ghost is not None:
            self.ghost.visible = bool(value)
        elif kind == cmd.HAND_BACK and self.pilot.hand_back(self.bridge.driver_keys()):
            self._event("handed the wheel back to the agent (T)")

    def _agent_view(self) -> AgentView | None:
        """The HUD's agent part (``None`` without an agent)."""
        label = self.pilot.agent_label
        if label is None:
            return None
        self._refresh_result()
        last = self._last
        action = (0.0, 0.0) if last is None else (float(last.action[0]), float(last.action[1]))
        proposal = None if last is None or last.proposal is None else (float(last.proposal[0]), float(last.proposal[1]))
        ref = self._reference()
        if self.reference is None:
            reference = ""
        elif ref is None:
            reference = "computing…"
        else:
            reference = f"{ref.time_s:.1f} s" if ref.success else "not finished"
        ghost = None if self.ghost is None else f"{self.ghost.label}, {self.ghost.status()}"
        state = self.u.vehicle_state()
        return AgentView(
            mode=self.config.mode,
            vehicle=self.config.vehicle,
            agent_label=label,
            driver=self.pilot.label,
            action=action,
            proposal=proposal,
            position=(float(state["x"]), float(state["y"])),
            speed_factor=self.speed,
            user_paused=self.user_paused,
            reference=reference,
            ghost=ghost,
            handback_in_s=self.pilot.handback_in_s(float(self.u.control_dt)),
            last_result=self._result,
        )


__all__ = ["AgentDriving", "compare"]
