"""The recording loop: one thread that owns the env, the demo file and every change to the page.

At the env's control rate (20 Hz) :meth:`Session.run` ticks; every tick it

1. applies the queued :class:`~demo_rl.record.commands.Command` objects (from the page's widgets, the driver's
   shortcut keys, or scripts),
2. reads the driving tab's held keys from the :class:`~demo_rl.record.keybridge.KeyBridge`, asks its
   :class:`~demo_rl.record.pilot.Pilot` for the action (the keys' for ``record``, the agent's for ``watch``, the
   agent's unless the person holds a key for ``record --assist``) and steps the env once (``watch``: ``speed``
   times per tick on average; a ghost steps with it),
3. writes the step if recording; when the episode terminates or is truncated it writes the episode and resets
   (a new random map when the map is ``random``),
4. moves the vehicle in the scene and refreshes every tab's panel.

With ``record --perturb LEVEL`` (DART, :mod:`demo_rl.data.perturb`) step 2 pushes the keys' action off now and
then: the env steps with the perturbed action, the file stores the keys' action as the label with the applied one
and a flag, and the HUD says "PERTURBING" while a perturbation is applied and the session's level throughout.

viser callbacks and the bridge only enqueue commands. A tab's widgets count only once its page has connected to
the bridge with its token from an allowed origin (:meth:`KeyBridge.proven`); until then its commands are ignored,
so a foreign page that reached viser's websocket cannot press the recorder's buttons. While no tab drives (or
``watch`` is paused with Space), the simulation is paused (the loop keeps ticking). ``watch`` has no demo file (a
:class:`~demo_rl.record.pilot.NullWriter`) and never records. An episode is written only from its reset: starting
the recording restarts the episode. Stopping the recording keeps the episode in progress as an unfinished one
(``success`` false, its last step truncated), and so does "end & keep", which then starts the next episode;
"discard" drops it and restarts it, a new map drops it too, and ending the session (Ctrl-C, the time limit) drops
it. Each of these says what became of the episode in the HUD, in the log and through the ``on_event`` callback.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import logging
import queue
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import viser

from demo_rl.data import DemoWriter
from demo_rl.data.perturb import Perturber, perturb_rng
from demo_rl.errors import DemoRLError
from demo_rl.keymap import SHORTCUTS, key_state_vector
from demo_rl.record import commands as cmd
from demo_rl.record.agent_session import AgentDriving
from demo_rl.record.commands import Command
from demo_rl.record.config import RecorderConfig, clean_participant
from demo_rl.record.ghost import Ghost, ReferenceTimes
from demo_rl.record.keybridge import KeyBridge
from demo_rl.record.page import KeyCapturePage
from demo_rl.record.panel import ClientPanel, HudView, PanelSettings
from demo_rl.record.pilot import Decision, NullWriter, Pilot
from demo_rl.record.scene import MazeScene, apply_camera, client_aspect, set_initial_camera, top_down_camera
from demo_rl.record.timing import TickClock

logger = logging.getLogger(__name__)

ENV_INFO_KEYS = ("time_s", "checkpoints_passed", "checkpoints_total", "collisions", "success", "path_length_m")
"""Info keys of the env recorded per step."""
RECORDER_INFO_KEYS = ("vehicle_x", "vehicle_y", "vehicle_heading", "vehicle_speed", "wall_time_s")
"""Per-step values the recorder adds to the info: pose (m, rad), speed (m/s), wall seconds since reset."""
INFO_KEYS = ENV_INFO_KEYS + RECORDER_INFO_KEYS
"""The ``info_keys`` of the files the recorder writes."""
DRIVER = "human"
"""The ``driver`` attribute of recorded episodes."""
STEP_LOG_LENGTH = 20 * 60 * 10
"""Steps kept in :meth:`Session.step_log` (10 minutes at 20 Hz)."""
_RATE_EVERY = 20  # ticks between loop-rate estimates for the HUD


@dataclasses.dataclass(frozen=True)
class StepRecord:
    """One env step as the loop applied it."""

    wall_time: float
    """``time.time()`` when the keys were read and the action applied (s)."""
    keys: frozenset[str]
    """The driver's held keys."""
    action: tuple[float, float]
    """The action passed to ``env.step`` (with ``record --perturb``: the perturbed one)."""
    episode_step: int
    """Index of the step in its episode."""
    recording: bool
    """Whether the step was written."""
    intervention: bool | None = None
    """Whether the person drove (``None`` when no agent is at the wheel)."""
    proposal: tuple[float, float] | None = None
    """The agent's proposed action (``None`` when no agent is at the wheel)."""
    perturbed: bool = False
    """Whether ``action`` was perturbed away from the keys' (``record --perturb``)."""


class Session(AgentDriving):
    """The state of a recording session, driven by :meth:`run` in the loop thread."""

    def __init__(
        self,
        config: RecorderConfig,
        *,
        env: Any,
        writer: DemoWriter | NullWriter,
        server: viser.ViserServer,
        bridge: KeyBridge,
        page: KeyCapturePage,
        map_specs: dict[str, Any],
        map_label: str,
        on_event: Callable[[str], None] | None = None,
        pilot: Pilot | None = None,
        ghost: Ghost | None = None,
        reference: ReferenceTimes | None = None,
        shortcuts: Mapping[str, str] = SHORTCUTS,
    ) -> None:
        """Take over the opened resources and start the first episode (drawn in the scene).

        Args:
            config: The session's settings.
            env: The ``gymnasium.make`` env (car or drone maze).
            writer: The open demo file.
            server: The viser server.
            bridge: The started key bridge.
            page: The key-capture page installed in ``server``.
            map_specs: The page's map choices: label → env map spec (``None`` = random map per episode).
            map_label: The initial choice.
            on_event: Called (in the loop thread) with one line whenever an episode is saved, kept, discarded
                or dropped; the same line is logged and shown in the HUD.
            pilot: Who drives (:mod:`demo_rl.record.pilot`); the keyboard by default.
            ghost: ``watch``'s ghost, stepped in lockstep.
            reference: The heuristic's times per map, for the HUD.
            shortcuts: The page's one-shot keys: ``KeyboardEvent.code`` → command.
        """
        self.config = config
        self.env = env
        self.u: Any = env.unwrapped
        self.writer = writer
        self.server = server
        self.bridge = bridge
        self.page = page
        self.map_specs = dict(map_specs)
        self.map_label = map_label
        self.clock = TickClock(float(self.u.control_dt))
        self.scene = MazeScene(server, show_lidar=config.show_lidar)
        self.commands: queue.SimpleQueue[Command] = queue.SimpleQueue()
        self.reason = ""
        self._lock = threading.Lock()
        self._log: collections.deque[StepRecord] = collections.deque(maxlen=STEP_LOG_LENGTH)
        self._panels: dict[int, ClientPanel] = {}
        self._fitted: dict[int, float] = {}
        self._unproven_warned: set[int] = set()
        self.ignored_commands = 0
        """Widget commands ignored because their tab had not proven its bridge token."""
        self._difficulty = config.difficulty
        self._participant = config.participant
        self._seeds = np.random.default_rng(config.seed)
        self._seed = 0
        self._recording = config.start_recording or config.mode == "assist"  # assist records from step one
        self.saved = 0
        self.saved_steps = 0
        self.dropped_steps = 0
        """Recorded steps of the unfinished episode dropped when the session ended (0: none)."""
        self._on_event = on_event
        self._message = ""
        self._drawn_map = ""
        self._ep_difficulty: float | None = None
        self._ep_steps = 0
        self._ep_corrections = 0
        """Recorded steps of the episode in progress where the person had the wheel (``record --assist``)."""
        self._ep_wall0 = 0.0
        self._info: dict[str, Any] = {}
        self._loop_hz = 0.0
        self._ticks = 0
        self._t_start = time.monotonic()
        self.pilot = pilot if pilot is not None else Pilot()
        self.ghost = ghost
        self.reference = reference
        self.shortcuts = shortcuts
        self.user_paused = False
        self.speed = config.speed
        self._credit = 0.0
        self._obs: Any = None
        self._last: Decision | None = None
        self._result = ""
        self._perturber: Perturber | None = None
        self._perturbing = False
        """Whether the last step applied a perturbed action (``record --perturb``)."""
        self.perturbed_steps = 0
        """Steps of this session whose applied action was perturbed."""
        self.episodes_driven = 0
        """Episodes an agent finished (reached the goal or the time limit)."""
        self._reset(new_seed=True)
        self._status = self._view()

    # ------------------------------------------------------------------------------------------- queries
    def status(self) -> HudView:
        """The latest snapshot (thread-safe)."""
        with self._lock:
            return self._status

    def step_log(self) -> list[StepRecord]:
        """The recent steps, oldest first (thread-safe copy)."""
        with self._lock:
            return list(self._log)

    # ------------------------------------------------------------------------------------------ the loop
    def run(self, stop: threading.Event) -> None:
        """Tick until ``stop`` is set, the episode limit or the time limit; then close the demo file.

        Args:
            stop: Ends the loop at the next tick.
        """
        self._t_start = time.monotonic()
        self.clock.restart()
        limit = self.config.time_limit_s
        try:
            while self.clock.wait(stop):
                if limit is not None and time.monotonic() - self._t_start >= limit:
                    self.reason = "time limit"
                    break
                self._tick()
                self.clock.done()
                if self.reason:
                    break
            if not self.reason:
                self.reason = "stopped"
        except BaseException:
            self.reason = "error"
            raise
        finally:
            self._finish()

    def _tick(self) -> None:
        self._ticks += 1
        while True:
            try:
                command = self.commands.get_nowait()
            except queue.Empty:
                break
            self.apply(command)
        for event in self.bridge.poll_events():
            kind = self.shortcuts.get(event.code)
            if kind is not None:
                self.apply(Command(kind))
        if self.bridge.driver is not None and not self.reason and not self.user_paused:
            self._credit += self.speed  # watch's playback speed: steps per tick, on average
            while self._credit >= 1.0 and not self.reason:
                self._credit -= 1.0
                self._step(self.bridge.driver_keys())
        self._fit_cameras()
        if self._ticks % _RATE_EVERY == 0:
            self._loop_hz = self.clock.timing().achieved_hz
        self._publish()

    def _step(self, keys: frozenset[str]) -> None:
        wall = time.time()
        decision = self.pilot.decide(self._obs, keys, self.env, self.config.vehicle)
        action, proposal = decision.action, decision.proposal
        applied = action
        if self._perturber is not None:  # record --perturb: the keys' action is the label, the env gets applied
            applied, self._perturbing = self._perturber.apply(action)
            self.perturbed_steps += self._perturbing
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self._obs, self._last = obs, decision
        record = self._recording and self.writer.in_episode
        assisted = proposal is not None and self.config.mode == "assist"
        pair = None if proposal is None else (float(proposal[0]), float(proposal[1]))
        with self._lock:
            self._log.append(
                StepRecord(
                    wall, keys, (float(applied[0]), float(applied[1])), self._ep_steps, record,
                    decision.intervention if proposal is not None else None, pair, self._perturbing,
                )
            )  # fmt: skip
        self._ep_steps += 1
        self._info = info
        if record and assisted and decision.intervention:
            self._ep_corrections += 1
        if record:
            self.writer.add_step(
                action,
                obs,
                reward,
                terminated,
                truncated,
                keys=key_state_vector(keys),
                info=self._record_info(info, wall),
                intervention=decision.intervention if assisted else None,
                agent_action=proposal if assisted else None,
                applied_action=applied if self._perturber is not None else None,
            )
        self.scene.update(self.u)
        if self.ghost is not None:
            self.ghost.step(self.u)
            self.ghost.update_scene()
        if not (terminated or truncated):
            return
        self._episode_result(info)
        if record:
            steps = self.writer.episode_steps
            index = self.writer.end_episode(success=bool(info["success"]), time_s=float(info["time_s"]))
            how = "reached the goal" if info["success"] else "hit the time limit, saved as not finished"
            self._saved(index, steps, f"{how} ({float(info['time_s']):.1f} s, {steps} steps)")
            if self.reason:
                return
        self._reset(new_seed=True)

    def _saved(self, index: int, steps: int, how: str) -> None:
        """Count a written episode, say so, and end the session at its episode limit."""
        self.saved += 1
        self.saved_steps += steps
        self._event(f"saved episode {index + 1} of the file: {how}")
        limit = self.config.max_episodes
        if limit is not None and self.saved >= limit:
            self.reason = "max episodes"

    def _event(self, text: str) -> None:
        """Show ``text`` in the HUD, log it and pass it to ``on_event``."""
        self._message = text
        logger.info("%s", text)
        if self._on_event is not None:
            self._on_event(text)

    def _recorded(self) -> tuple[int, float]:
        """Steps and simulated seconds of the episode being recorded (``(0, 0.0)`` if none)."""
        steps = self.writer.episode_steps if self._recording else 0
        return steps, float(self._info.get("time_s", 0.0)) if steps else 0.0

    def _keep_episode(self, why: str) -> bool:
        """Write the episode in progress as unfinished (success false, last step truncated); whether it was."""
        steps, time_s = self._recorded()
        if not steps:
            return False
        index = self.writer.end_episode(success=False, time_s=time_s, truncate=True)
        self._saved(index, steps, f"{why}, kept as not finished ({time_s:.1f} s, {steps} steps)")
        return True

    def _drop_episode(self, why: str) -> None:
        """Say that the episode in progress is dropped (the caller resets or ends the session)."""
        steps, time_s = self._recorded()
        if steps:
            self._event(f"discarded the episode in progress ({time_s:.1f} s, {steps} steps, not saved): {why}")

    def _reset(self, *, new_seed: bool) -> None:
        """Start an episode (same seed: the same random map again); begin writing it when recording."""
        if new_seed:
            self._seed = int(self._seeds.integers(0, 2**31 - 1))
        self.writer.discard_episode()
        obs, info = self.env.reset(seed=self._seed)
        self._obs, self._info, self._last, self._credit = obs, info, None, 0.0
        self.pilot.reset(self.env)
        self._perturber = self._new_perturber()
        self._perturbing = False
        self._ep_steps = 0
        self._ep_corrections = 0
        self._ep_wall0 = time.time()
        spec = self.map_specs[self.map_label]
        self._ep_difficulty = float(self.u.config.difficulty) if spec is None else None
        m = self.u.maze_map
        fingerprint = m.fingerprint()
        if fingerprint != self._drawn_map:
            self.scene.draw_map(self.u)
            self._drawn_map = fingerprint
            w, h = self.scene.arena_size
            set_initial_camera(self.server, top_down_camera(w, h))
            self._fitted.clear()
        else:
            self.scene.update(self.u)
        if self.ghost is not None:
            self.ghost.reset(self._seed, m)
        if self.reference is not None:
            self.reference.request(ReferenceTimes.key(self.u, self._seed), m, self._seed)
        if self._recording:
            self.writer.begin_episode(
                obs,
                map_spec=spec if isinstance(spec, str) else m.to_json(),
                driver=DRIVER if self.pilot.agent_label is None else f"assist:{self.pilot.agent_label}",
                seed=self._seed,
                difficulty=self._ep_difficulty,
                participant=self._participant,
                info=self._record_info(info, self._ep_wall0),
            )
        self.clock.restart()  # a reset (planning a random map) may take a few ticks' time

    def _new_perturber(self) -> Perturber | None:
        """The episode's perturbation process (``record --perturb``; seeded with its reset seed), or None."""
        settings = self.config.perturb
        if not settings.active:
            return None
        space = self.env.action_space
        return Perturber(settings, space.low, space.high, float(self.u.control_dt), perturb_rng(self._seed))

    def _record_info(self, info: dict[str, Any], wall: float) -> dict[str, Any]:
        state = self.u.vehicle_state()
        out = {key: info[key] for key in ENV_INFO_KEYS}
        out.update(
            vehicle_x=state["x"],
            vehicle_y=state["y"],
            vehicle_heading=state["heading"],
            vehicle_speed=state["speed"],
            wall_time_s=wall - self._ep_wall0,
        )
        return out

    def _finish(self) -> None:
        steps, time_s = self._recorded()
        if steps and self._ep_corrections and self._keep_assisted():
            steps = 0
        if steps:
            self.dropped_steps = steps
            self._event(
                f"session ended ({self.reason}): dropped the unfinished episode ({time_s:.1f} s, {steps} steps)"
            )
        self.writer.discard_episode()
        self.writer.close()
        with contextlib.suppress(Exception):  # the page may already be going away
            self._publish()

    def _keep_assisted(self) -> bool:
        """At the end of a ``record --assist`` session, keep the episode in progress if the person corrected the
        agent in it (the corrections are what the file is for); whether it was written."""
        try:
            return self._keep_episode(f"session ended ({self.reason}) with your corrections in the episode")
        except (DemoRLError, OSError):  # a full disk or a closed file: drop it as before, the error is logged
            logger.exception("could not keep the assisted episode in progress")
            return False

    # ------------------------------------------------------------------------------------------- commands
    def _allowed(self, command: Command) -> bool:
        if command.client_id is None or command.kind == cmd.CLIENT_DISCONNECTED:
            return True
        token = self.page.token_for(command.client_id)
        if token is None or not self.bridge.proven(token):
            self.ignored_commands += 1
            if command.client_id not in self._unproven_warned:
                self._unproven_warned.add(command.client_id)
                logger.warning(
                    "ignored %s from viser client %d: its page has not connected to the key bridge with its token",
                    command.kind,
                    command.client_id,
                )
            client = self.server.get_clients().get(command.client_id)
            if client is not None:
                client.add_notification(
                    "Not connected", "This tab's keyboard link is not connected yet.", auto_close_seconds=3.0
                )
            return False
        if command.kind not in cmd.CONTROL_COMMANDS:
            return True
        driver = self.page.driver_client_id()
        if driver is None or driver == command.client_id:
            return True
        client = self.server.get_clients().get(command.client_id)
        if client is not None:
            client.add_notification(
                "Watching", "Only the tab that drives controls the recording.", auto_close_seconds=3.0
            )
        return False

    def apply(self, command: Command) -> None:
        """Apply one command (loop thread only; others use :meth:`Recorder.submit`).

        Args:
            command: What to do; control commands of a watching tab are refused.
        """
        if not self._allowed(command):
            return
        kind, value = command.kind, command.value
        if kind == cmd.TOGGLE_RECORDING:
            kind = cmd.STOP_RECORDING if self._recording else cmd.START_RECORDING
        if kind == cmd.START_RECORDING and not self._recording:
            self._recording = True
            self._reset(new_seed=False)  # an episode is recorded from its reset
        elif kind == cmd.STOP_RECORDING and self._recording:
            if not self._keep_episode("recording stopped"):
                self._event("recording stopped (the episode had no recorded step; nothing saved)")
            self._recording = False
            self.writer.discard_episode()
        elif kind == cmd.END_EPISODE:
            if not self._recording:
                self._event("not recording: no episode to keep (press R to record)")
            elif not self._keep_episode("ended by the driver"):
                self._event("the episode has no recorded step yet: nothing to keep")
            elif not self.reason:
                self._reset(new_seed=True)
        elif kind == cmd.DISCARD_EPISODE:
            steps, _ = self._recorded()
            if steps:
                self._drop_episode("restarted it")
            else:
                self._event("restarted the episode (nothing recorded to discard)")
            self._reset(new_seed=False)
        elif kind == cmd.NEW_MAP:
            self._drop_episode("new map")
            self._reset(new_seed=True)
        elif kind == cmd.SET_MAP and value in self.map_specs and value != self.map_label:
            self._drop_episode(f"map changed to {value}")
            self.map_label = str(value)
            self.u.set_task(map=self.map_specs[self.map_label])
            self._reset(new_seed=True)
        elif kind == cmd.SET_DIFFICULTY:
            with contextlib.suppress(TypeError, ValueError):
                self._difficulty = min(1.0, max(0.0, float(value)))
                self.u.set_task(difficulty=self._difficulty)  # used by the next random map
        elif kind == cmd.SET_PARTICIPANT:
            self._participant = clean_participant(str(value))  # stored from the next episode on
        elif kind == cmd.SET_LIDAR:
            self.scene.show_lidar = bool(value)
            for panel in self._panels.values():
                panel.set_lidar(bool(value))
            self.scene.update(self.u)
        elif kind == cmd.TAKE_CONTROL and command.client_id is not None:
            token = self.page.token_for(command.client_id)
            if token is not None:
                self.bridge.set_driver(token)
        elif kind in (cmd.TOGGLE_PAUSE, cmd.SET_SPEED, cmd.SET_GHOST, cmd.HAND_BACK):
            self._apply_agent_command(kind, value)
        elif kind == cmd.CLIENT_CONNECTED:
            client = value
            if (
                client.client_id not in self._panels
                and client.client_id in self.server.get_clients()
                and self.page.allowed(client.client_id)  # no panel for a foreign page (being closed)
            ):
                self._panels[client.client_id] = ClientPanel(
                    client, self.commands.put, tuple(self.map_specs), self._settings(), self.config.mode
                )
        elif kind == cmd.CLIENT_DISCONNECTED and command.client_id is not None:
            self._panels.pop(command.client_id, None)
            self._fitted.pop(command.client_id, None)
            self._unproven_warned.discard(command.client_id)

    # ------------------------------------------------------------------------------------- page updates
    def _settings(self) -> PanelSettings:
        ghost = None if self.ghost is None else self.ghost.visible
        return PanelSettings(
            self.map_label, self._difficulty, self._participant, self.scene.show_lidar, self.speed, ghost
        )

    def _fit_cameras(self) -> None:
        """Fit each tab's camera to the arena once its viewport size is known (and again after resizing)."""
        w, h = self.scene.arena_size
        for cid, panel in self._panels.items():
            aspect = client_aspect(panel.client)
            if aspect is None:
                continue
            old = self._fitted.get(cid)
            if old is None or abs(aspect - old) > 0.02 * old:
                apply_camera(panel.client, top_down_camera(w, h, aspect))
                self._fitted[cid] = aspect

    def _view(self) -> HudView:
        info = self._info
        limit = self.config.time_limit_s
        spec = self.map_specs[self.map_label]
        return HudView(
            recording=self._recording,
            paused=self.bridge.driver is None,
            speed=float(self.u.vehicle_state()["speed"]),
            time_s=float(info["time_s"]),
            checkpoints_passed=int(info["checkpoints_passed"]),
            checkpoints_total=int(info["checkpoints_total"]),
            collisions=int(info["collisions"]),
            saved_session=self.saved,
            saved_file=int(self.writer.episodes_written),
            map_label=self.u.maze_map.name if spec is None else self.map_label,
            difficulty=self._ep_difficulty,
            participant=self._participant,
            loop_hz=self._loop_hz,
            max_episodes=self.config.max_episodes,
            time_left_s=None if limit is None else limit - (time.monotonic() - self._t_start),
            finished=self.reason or None,
            episode_steps=self._ep_steps,
            episode_seed=self._seed,
            driver_client_id=self.page.driver_client_id(),
            message=self._message,
            agent=self._agent_view(),
            perturb_level=self.config.perturb.level if self.config.perturb.active else 0.0,
            perturbing=self._perturbing,
        )

    def _publish(self) -> None:
        view = self._view()
        with self._lock:
            self._status = view
        settings = self._settings()
        connected = self.server.get_clients()
        for cid, panel in list(self._panels.items()):
            if cid not in connected:  # gone; its disconnect command is still queued
                continue
            token = self.page.token_for(cid)
            role = self.bridge.role(token) if token is not None else "offline"
            panel.update(view, role, settings if role != "driver" else None)
