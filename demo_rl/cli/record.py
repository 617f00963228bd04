"""``demo-rl record``: drive a vehicle from the keyboard in the browser and record the episodes.

The command body only parses options and calls :func:`demo_rl.record.recorder.run_recorder` (imported inside
the body, so ``demo-rl --help`` imports neither viser nor h5py). Ctrl-C (or SIGTERM) ends the session cleanly:
the finished episodes are already in the file, the unfinished one is dropped (and the summary says so); a
second Ctrl-C aborts. Every episode saved, kept, discarded or dropped is printed as it happens.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from types import FrameType
from typing import Annotated, Any

import typer

from demo_rl.cli.options import (
    DEFAULT_DIFFICULTY,
    DEFAULT_VEHICLE,
    Difficulty,
    MapSpec,
    PerturbLevel,
    SessionSeed,
    VehicleOption,
)
from demo_rl.text import plural


def _install_stop_handlers(stop: threading.Event) -> dict[int, Any]:
    """Make SIGINT/SIGTERM set ``stop`` (once; a second SIGINT raises KeyboardInterrupt as usual)."""
    previous: dict[int, Any] = {}

    def handler(signum: int, frame: FrameType | None) -> None:
        if stop.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.set()
        typer.echo("stopping… (Ctrl-C again to abort)", err=True)

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)
    return previous


def serve_page(config: Any, ready: Any) -> None:
    """Run the page's loop (``record`` and ``watch``) until Ctrl-C or SIGTERM, then print its summary."""
    from demo_rl.record.recorder import run_recorder

    stop = threading.Event()
    previous = _install_stop_handlers(stop)
    try:
        summary = run_recorder(config, stop, on_ready=ready, on_event=typer.echo)
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
    typer.echo(summary.describe())


Host = Annotated[str, typer.Option(help="Interface to serve the page on.")]
"""``--host`` of the record and watch pages."""
Port = Annotated[int, typer.Option(min=0, max=65535, help="Port of the page (0: any free port).")]
"""``--port`` of the record and watch pages."""
TimeLimit = Annotated[
    float | None, typer.Option(metavar="S", help="Stop after S wall-clock seconds.", show_default=False)
]
"""``--time-limit`` of the record and watch pages."""
Lidar = Annotated[bool, typer.Option("--lidar/--no-lidar", help="Draw the lidar rays.")]
"""``--lidar/--no-lidar`` of the record and watch pages."""
_Out = Annotated[
    Path | None,
    typer.Option(
        "--out",
        metavar="FILE.h5",
        help="Demo file to write (appended to if it exists); default: see above.",
        show_default=False,
    ),
]
_AllowOrigin = Annotated[
    list[str] | None,
    typer.Option(
        "--allow-origin",
        metavar="URL",
        help=(
            "Also accept the page opened under this origin, e.g. http://myhost:8080 typed on another "
            "machine with --host 0.0.0.0; repeatable. Other origins are refused."
        ),
        show_default=False,
    ),
]
_Assist = Annotated[
    str | None,
    typer.Option(
        metavar="MODEL",
        help="An agent drives (a model, heuristic or heuristic-quantised) and you take over with the keys.",
        show_default=False,
    ),
]


def record_command(
    vehicle: VehicleOption = DEFAULT_VEHICLE,
    map_spec: MapSpec = "random",
    difficulty: Difficulty = DEFAULT_DIFFICULTY,
    out: _Out = None,
    participant: Annotated[str, typer.Option(help="Pseudonymous name of the driver, stored with every episode.")] = "",
    host: Host = "127.0.0.1",
    allow_origin: _AllowOrigin = None,
    port: Port = 8080,
    max_episodes: Annotated[
        int | None, typer.Option(min=1, help="Stop after writing this many episodes.", show_default=False)
    ] = None,
    time_limit: TimeLimit = None,
    seed: SessionSeed = None,
    start_recording: Annotated[
        bool,
        typer.Option(
            "--start-recording", help="Record from the first episode (no need to press R; --assist always does)."
        ),
    ] = False,
    lidar: Lidar = True,
    assist: _Assist = None,
    perturb: PerturbLevel = 0.0,
) -> None:
    """Serve the recording page, drive with the keyboard and record episodes to an HDF5 demo file.

    Keys in the page (click the 3D view first): W A S D or the arrows drive. R starts recording; R again
    stops it and keeps the episode in progress, saved as not finished (success false, last step
    truncated). E ends the episode, keeps it as not finished and starts the next one. X or Backspace
    discards the episode in progress and restarts it. N draws a new map (discarding the episode in
    progress). An episode that reaches the goal, or the 150 s limit, is saved by itself. Ctrl-C here ends
    the session and drops the episode in progress.

    Without --out the demo file is demos/PARTICIPANT-VEHICLE.h5 (anonymous without --participant).

    With --assist the agent drives and recording runs from the first step (R stops and starts it as
    above): press a driving key and you have the wheel at once; release every driving key for 1 s, or
    press T, and the agent takes it back. Every step stores who drove (interventions) and the agent's
    proposed action, for pretrain --method hg-dagger. Ctrl-C keeps the episode in progress if you took
    the wheel in it (as not finished), and drops it otherwise.

    With --perturb LEVEL the car is pushed off your keys now and then (the page says PERTURBING while it
    is): steer it back. The file stores your keys' action as the label, the applied one and a flag per step.
    """
    from demo_rl.data.perturb import PerturbConfig
    from demo_rl.maps.builtin import TEST_MAPS
    from demo_rl.record.config import RecorderConfig, default_out_path
    from demo_rl.record.recorder import Recorder

    config = RecorderConfig(
        out=out if out is not None else default_out_path(participant, vehicle),
        vehicle=vehicle,
        map=map_spec,
        difficulty=difficulty,
        participant=participant,
        host=host,
        port=port,
        allowed_origins=tuple(allow_origin or ()),
        max_episodes=max_episodes,
        time_limit_s=time_limit,
        seed=seed,
        start_recording=start_recording,
        show_lidar=lidar,
        agent=assist,
        perturb=PerturbConfig(level=perturb),
    )
    if map_spec.strip().upper() in TEST_MAPS:
        typer.echo(
            f"warning: {map_spec.upper()} is a test map; demos recorded on it must not be used for training",
            err=True,
        )

    def ready(rec: Recorder) -> None:
        for line in ready_lines(config, rec.url, rec.episodes_at_start):
            typer.echo(line)

    serve_page(config, ready)


def ready_lines(config: Any, url: str, episodes_at_start: int) -> list[str]:
    """What ``record`` prints once its page is up: the URL, who drives, where it writes and what the keys do."""
    existing = f" ({plural(episodes_at_start, 'episode')} already in it)" if episodes_at_start else ""
    lines = [f"recording page: {url}"]
    if config.agent is not None:
        lines.append(f"{config.agent} drives; a driving key takes the wheel, 1 s without one (or T) hands it back")
        lines.append(
            f"writing to {config.out}{existing}; recording from the first step (R stops it and keeps the episode, "
            "E ends & keeps it, X discards it); Ctrl-C quits and keeps the episode if you took the wheel in it"
        )
        return lines
    start = "recording from the first step" if config.start_recording else "press R in the page to start recording"
    if config.perturb.active:
        lines.append(f"perturbing the applied action at level {config.perturb.level:g} (the page says when)")
    lines.append(
        f"writing to {config.out}{existing}; {start} (R again stops it and keeps the episode, E ends & "
        "keeps it, X discards it), Ctrl-C to quit"
    )
    return lines


def register(app: typer.Typer) -> None:
    """Add the ``record`` command to the top-level app."""
    app.command("record")(record_command)


__all__ = ["Host", "Lidar", "Port", "TimeLimit", "ready_lines", "record_command", "register", "serve_page"]
