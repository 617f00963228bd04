"""``demo-rl record`` in-process: start the page, the key bridge and the loop; stop them cleanly.

:class:`Recorder` opens everything a session needs (the env, the demo file, the viser server, the
:class:`~demo_rl.record.keybridge.KeyBridge` and the key-capture page), hands it to a
:class:`~demo_rl.record.session.Session` and runs the session's loop in one thread. :func:`run_recorder` is the
blocking form the CLI uses; tests use :class:`Recorder` directly to drive the page meanwhile.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import io
import logging
import socket
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from demo_rl.errors import DemoRLError, RecordError
from demo_rl.record import commands as cmd
from demo_rl.record.commands import Command
from demo_rl.record.config import RecorderConfig
from demo_rl.record.panel import HudView
from demo_rl.record.session import INFO_KEYS, RECORDER_INFO_KEYS, Session, StepRecord
from demo_rl.record.timing import LoopTiming
from demo_rl.text import plural

if TYPE_CHECKING:
    from demo_rl.data import DemoWriter

logger = logging.getLogger(__name__)

STALE_AFTER_S = 1.0
"""A tab silent this long (s) has its keys released. Longer than the bridge's default: a page busy rendering
(software WebGL, a slow laptop) can miss a few 100 ms heartbeats. Blur, hidden and closed tabs release their
keys at once regardless."""
HANDOVER_AFTER_S = 5.0
"""A driving tab silent this long (s) hands the driver role to another open tab. A tab stalled by rendering
(e.g. while a second tab loads the page) keeps control; a closed tab hands it on at once."""
TRAINING_MAP_LABELS = ("A", "B", "C")
"""Built-in maps offered in the page (the test maps D and E only when asked for on the command line)."""


@dataclasses.dataclass(frozen=True)
class RecordSummary:
    """The outcome of a session."""

    out: Path | None
    """The demo file (``None``: ``watch``, nothing recorded)."""
    episodes_written: int
    """Episodes written in this session."""
    steps_written: int
    """Steps of those episodes."""
    episodes_in_file: int
    """Episodes in the file at the end (including earlier sessions')."""
    stop_reason: str
    """``stopped``, ``max episodes``, ``time limit`` or ``error``."""
    timing: LoopTiming
    """The loop's rate and jitter."""
    dropped_steps: int = 0
    """Recorded steps of the unfinished episode dropped when the session ended (0: none was in progress)."""
    removed_empty: bool = False
    """The session created :attr:`out`, saved no episode and removed the empty file again."""
    episodes_driven: int = 0
    """``watch``: episodes the agent finished (reached the goal or the time limit)."""

    def describe(self) -> str:
        """Two lines for the CLI (three when an unfinished episode was dropped)."""
        if self.out is None:
            return f"{self.stop_reason}: watched {plural(self.episodes_driven, 'episode')}\n{self.timing.summary()}"
        if self.removed_empty:
            text = f"{self.stop_reason}: wrote 0 episodes; no episode saved, so {self.out} was not kept"
        else:
            text = (
                f"{self.stop_reason}: wrote {plural(self.episodes_written, 'episode')}, "
                f"{plural(self.steps_written, 'step')} to "
                f"{self.out} ({plural(self.episodes_in_file, 'episode')} in the file)"
            )
        if self.dropped_steps:
            text += (
                f"\ndropped the unfinished episode in progress ({plural(self.dropped_steps, 'step')}); to keep one, "
                "press R (stop recording) or E (end & keep) in the page before quitting"
            )
        return f"{text}\n{self.timing.summary()}"


def check_port_free(host: str, port: int) -> None:
    """Fail early if ``host:port`` cannot be bound (viser itself would silently move to the next port).

    Args:
        host: Interface.
        port: TCP port; 0 always passes.

    Raises:
        RecordError: If the port is in use or the address cannot be bound.
    """
    if port == 0:
        return
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as asyncio's servers do
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise RecordError(f"port {port} on {host} is already in use; choose another with --port") from None
            raise RecordError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Swallow stdout (viser's unconditional ``rich.print`` banners) while starting or stopping the server."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _quietly(fn: Callable[[], None]) -> None:
    with _quiet():
        fn()


def page_url(host: str, port: int) -> str:
    """The page's address for a host and port."""
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def _map_choices(map_arg: str) -> tuple[dict[str, Any], str]:
    """The page's map choices (label → env map spec, ``None`` = random) and the label of ``map_arg``.

    Raises:
        MapError: If ``map_arg`` is neither ``random``, a built-in name nor a loadable map file.
    """
    from demo_rl.maps.builtin import BUILTIN_NAMES, resolve_map

    specs: dict[str, Any] = {"random": None, **{name: name for name in TRAINING_MAP_LABELS}}
    arg = map_arg.strip()
    if arg.lower() == "random":
        return specs, "random"
    if arg.upper() in BUILTIN_NAMES:
        specs.setdefault(arg.upper(), arg.upper())
        return specs, arg.upper()
    label = f"file: {Path(arg).name}"[:60]
    specs[label] = resolve_map(arg)
    return specs, label


class Recorder:
    """One recording session; the loop is described in :mod:`demo_rl.record.session`.

    Typical use (what :func:`run_recorder` does)::

        with Recorder(config) as rec:      # starts the page, the bridge and the loop
            print(rec.url)
            rec.wait()                     # until max episodes, time limit or stop()
        print(rec.summary().describe())
    """

    def __init__(
        self,
        config: RecorderConfig,
        stop_event: threading.Event | None = None,
        *,
        on_event: Callable[[str], None] | None = None,
    ) -> None:
        """Prepare a session (nothing runs until :meth:`start`).

        Args:
            config: The session's settings.
            stop_event: Setting it ends the session (e.g. from a signal handler); one is created if omitted.
            on_event: Called from the loop thread with one line whenever an episode is saved, kept, discarded
                or dropped (the CLI prints it).
        """
        self.config = config
        self._on_event = on_event
        self._stop = stop_event if stop_event is not None else threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._closed = False
        self._closers: list[Callable[[], None]] = []  # called in reverse order by close()
        self._session: Session | None = None
        self.episodes_at_start = 0
        """Episodes the output file held when the session started."""
        self.removed_empty = False
        """Whether closing removed the output file this session had created but written no episode to."""

    # ------------------------------------------------------------------------------------------ lifecycle
    def start(self) -> Recorder:
        """Open the env and the demo file, start the page and the key bridge, then the loop thread.

        Returns:
            ``self``.

        Raises:
            RecordError: If the port is in use or a server cannot start.
            MapError: If the map cannot be loaded.
            DemoFileError: If the output file exists and does not match this env.
        """
        if self._thread is not None or self._closed:
            raise RecordError("a Recorder can be started only once")
        try:
            self._session = self._open()
        except BaseException:
            self.close()
            raise
        self._thread = threading.Thread(target=self._run, name="demo-rl-record-loop", daemon=True)
        self._thread.start()
        return self

    def _open(self) -> Session:
        import gymnasium
        import viser

        from demo_rl.envs.registration import ENV_IDS
        from demo_rl.record.agents import make_ghost, make_pilot, make_reference, shortcuts_for
        from demo_rl.record.keybridge import KeyBridge, KeyBridgeConfig
        from demo_rl.record.keyproto import page_origins
        from demo_rl.record.page import KeyCapturePage, PageConfig, install_loading_notice
        from demo_rl.record.pilot import NullWriter

        cfg = self.config
        check_port_free(cfg.host, cfg.port)
        map_specs, label = _map_choices(cfg.map)
        env = gymnasium.make(ENV_IDS[cfg.vehicle], map=map_specs[label], difficulty=cfg.difficulty)
        self._closers.append(env.close)
        pilot = make_pilot(cfg, env)  # a bad model fails here, before any file or server
        ghost = make_ghost(cfg, map_specs[label])
        if ghost is not None:
            self._closers.append(ghost.close)
        reference = make_reference(cfg)
        if reference is not None:
            self._closers.append(reference.close)
        writer: DemoWriter | NullWriter = NullWriter() if cfg.out is None else self._open_writer(env)
        with _quiet():  # viser prints a banner with its websocket URL even when not verbose
            server = viser.ViserServer(host=cfg.host, port=cfg.port, label=f"demo-rl {cfg.mode}", verbose=False)
        self._closers.append(lambda: _quietly(server.stop))
        if cfg.port != 0 and server.get_port() != cfg.port:  # lost a race for the port
            raise RecordError(f"port {cfg.port} on {cfg.host} is already in use; choose another with --port")
        server.gui.configure_theme(show_share_button=False)
        server.gui.main_panel.dock_right()
        install_loading_notice(server)  # before the session draws the scene: every tab shows it first
        bridge = KeyBridge(
            KeyBridgeConfig(
                host=cfg.host,
                port=0,
                stale_after_s=STALE_AFTER_S,
                handover_after_s=HANDOVER_AFTER_S,
                allowed_origins=page_origins(cfg.host, server.get_port(), cfg.allowed_origins),
            )
        ).start()
        self._closers.append(bridge.stop)
        shortcuts = shortcuts_for(cfg)
        page = KeyCapturePage(server, bridge, PageConfig(event_codes=tuple(shortcuts)))
        self._closers.append(page.close)
        if ghost is not None:
            ghost.server = server
        session = Session(
            cfg,
            env=env,
            writer=writer,
            server=server,
            bridge=bridge,
            page=page,
            map_specs=map_specs,
            map_label=label,
            on_event=self._on_event,
            pilot=pilot,
            ghost=ghost,
            reference=reference,
            shortcuts=shortcuts,
        )
        server.on_client_connect(lambda c: session.commands.put(Command(cmd.CLIENT_CONNECTED, c)))
        server.on_client_disconnect(
            lambda c: session.commands.put(Command(cmd.CLIENT_DISCONNECTED, client_id=c.client_id))
        )
        for client in server.get_clients().values():  # connected before the callbacks existed
            session.commands.put(Command(cmd.CLIENT_CONNECTED, client))
        return session

    def _open_writer(self, env: Any) -> DemoWriter:
        """Open (create or append to) the demo file of a recording."""
        from demo_rl.data import DemoMetadata, DemoWriter
        from demo_rl.keymap import KEY_NAMES

        cfg = self.config
        assert cfg.out is not None
        u: Any = env.unwrapped
        assist = (
            f" Assisted driving: the agent {cfg.agent} drove, the person took the wheel with any driving key and "
            f"handed it back after {cfg.handback_s:g} s without one (or T); interventions says who drove each "
            "step (1 = the person), agent_actions holds the agent's proposed action at every step."
            if cfg.mode == "assist"
            else ""
        )
        if cfg.perturb.active:
            assist += (
                f" Perturbed driving (--perturb {cfg.perturb.level:g}): now and then the applied action was pushed off "
                "the keys' (demo_rl.data.perturb); actions and key_states hold the person's keys (the label), "
                "applied_actions what the env stepped with, perturbed where the two differ."
            )
        meta = DemoMetadata.for_env(
            env,
            observation_layout=u.observation_layout,
            control_rate_hz=1.0 / float(u.control_dt),
            env_config={},
            key_names=KEY_NAMES,
            info_keys=INFO_KEYS,
            description=(
                f"Keyboard demonstrations ({cfg.vehicle}) recorded with `demo-rl record`. The map, difficulty "
                "and seed of every episode are stored with the episode (env_config holds only the settings "
                "common to all episodes). key_states are the KeyboardEvent.code keys held during each step; "
                f"the infos {', '.join(RECORDER_INFO_KEYS)} are added by the recorder (vehicle pose in m and "
                "rad, speed in m/s, wall-clock seconds since the reset)." + assist
            ),
            assisted=cfg.mode == "assist",
            perturbation=cfg.perturb.to_json_dict() if cfg.perturb.active else None,
        )
        existed = cfg.out.exists()
        writer = DemoWriter(cfg.out, meta)
        if not existed:  # runs after writer.close (closers run in reverse order)
            self._closers.append(lambda: self._remove_if_empty(writer))
        self._closers.append(writer.close)  # drops an unfinished episode (the loop already did)
        self.episodes_at_start = writer.episodes_written
        return writer

    def _remove_if_empty(self, writer: DemoWriter) -> None:
        """Delete the demo file this session created if it holds no episode (a file the user chose to append to
        is always kept)."""
        if writer.episodes_written == 0:
            writer.path.unlink(missing_ok=True)
            self.removed_empty = True

    def _run(self) -> None:
        assert self._session is not None
        try:
            self._session.run(self._stop)
        except BaseException as exc:  # re-raised by run_recorder; the session still ended cleanly
            if isinstance(exc, DemoRLError):  # e.g. a full disk: the CLI prints its one line, no traceback
                logger.info("recorder loop stopped: %s", exc)
            else:
                logger.exception("recorder loop failed")
            self._error = exc
        finally:
            self._done.set()

    def stop(self) -> None:
        """Ask the loop to end (the unfinished episode is dropped, and reported); returns at once."""
        self._stop.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the loop to end (stop, max episodes, time limit or an error).

        Args:
            timeout: Maximum wait (s); ``None`` waits until it ends.

        Returns:
            Whether the loop has ended.
        """
        return self._done.wait(timeout)

    def close(self) -> None:
        """Stop the loop, then the page, the bridge, the server, the demo file and the env (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            if self._thread.is_alive():  # pragma: no cover - a hung env step
                logger.warning("the recorder loop did not stop within 10 s")
        for close in reversed(self._closers):
            try:
                close()
            except Exception:  # keep closing the others
                logger.exception("error while shutting the recorder down")
        self._closers.clear()

    def __enter__(self) -> Recorder:
        """Start the session.

        Returns:
            ``self``.
        """
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Close the session."""
        self.close()

    # ------------------------------------------------------------------------------------------- queries
    @property
    def session(self) -> Session:
        """The running session (its bridge, page, server, scene).

        Raises:
            RecordError: If the recorder was not started.
        """
        if self._session is None:
            raise RecordError("recorder is not started")
        return self._session

    @property
    def port(self) -> int:
        """The page's TCP port."""
        return int(self.session.server.get_port())

    @property
    def url(self) -> str:
        """The page's address."""
        return page_url(self.config.host, self.port)

    @property
    def error(self) -> BaseException | None:
        """The exception that ended the loop, if any."""
        return self._error

    def submit(self, command: Command) -> None:
        """Queue a command for the loop (thread-safe); commands without ``client_id`` are always allowed."""
        self.session.commands.put(command)

    def status(self) -> HudView:
        """The latest snapshot of the session (thread-safe)."""
        return self.session.status()

    def step_log(self) -> list[StepRecord]:
        """The recent env steps, oldest first: when each action was applied and from which keys."""
        return self.session.step_log()

    def timing(self, since: float | None = None) -> LoopTiming:
        """The loop's rate and jitter so far.

        Args:
            since: Only the ticks from this ``session.clock.now()`` on; ``None``: the whole session.

        Returns:
            The loop's statistics.
        """
        return self.session.clock.timing(since)

    def summary(self) -> RecordSummary:
        """What the session wrote."""
        s = self.session
        return RecordSummary(
            out=self.config.out,
            episodes_written=s.saved,
            steps_written=s.saved_steps,
            episodes_in_file=int(s.writer.episodes_written),
            stop_reason=s.reason or "running",
            timing=self.timing(),
            dropped_steps=s.dropped_steps,
            removed_empty=self.removed_empty,
            episodes_driven=s.episodes_driven,
        )


def run_recorder(
    config: RecorderConfig,
    stop_event: threading.Event | None = None,
    *,
    on_ready: Callable[[Recorder], None] | None = None,
    on_event: Callable[[str], None] | None = None,
) -> RecordSummary:
    """Run a recording session until ``stop_event`` is set, ``max_episodes`` were written or the time limit.

    Args:
        config: The session's settings.
        stop_event: Set it (from another thread or a signal handler) to end the session cleanly.
        on_ready: Called with the started :class:`Recorder` (e.g. to print its URL).
        on_event: Called from the loop thread with one line whenever an episode is saved, kept, discarded or
            dropped.

    Returns:
        What the session wrote and how well the loop kept its rate.

    Raises:
        RecordError: If the page cannot be served (e.g. port in use).
        MapError: For a map that cannot be loaded.
        DemoFileError: For an output file of another env; or whatever made the loop fail.
    """
    with Recorder(config, stop_event, on_event=on_event) as rec:
        if on_ready is not None:
            on_ready(rec)
        while not rec.wait(0.5):  # short waits keep the main thread responsive to signals
            pass
    if rec.error is not None:
        raise rec.error
    return rec.summary()
