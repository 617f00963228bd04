"""``demo-rl watch``: an agent drives in the recording page, live, beside an optional ghost.

The command body only parses options and calls :func:`demo_rl.record.recorder.run_recorder` with a
:class:`~demo_rl.record.config.RecorderConfig` without a demo file (imported inside the body, so ``demo-rl
--help`` imports neither viser nor torch). Ctrl-C ends it.
"""

from __future__ import annotations

from typing import Annotated

import typer

from demo_rl.cli.options import (
    DEFAULT_DIFFICULTY,
    DEFAULT_VEHICLE,
    Difficulty,
    MapSpec,
    SessionSeed,
    VehicleOption,
)
from demo_rl.cli.record import Host, Lidar, Port, TimeLimit


def register(app: typer.Typer) -> None:
    """Add the ``watch`` command to the top-level app."""

    @app.command("watch")
    def watch(
        agent: Annotated[
            str,
            typer.Option(
                metavar="AGENT",
                help="The agent that drives: a model zip or run folder, heuristic, heuristic-quantised or human-model.",
                show_default=False,
            ),
        ],
        vehicle: VehicleOption = DEFAULT_VEHICLE,
        map_spec: MapSpec = "random",
        difficulty: Difficulty = DEFAULT_DIFFICULTY,
        speed: Annotated[
            float, typer.Option(metavar="X", help="Playback speed: 0.25, 0.5, 1, 2 or 4 × real time.")
        ] = 1.0,
        ghost: Annotated[
            str | None,
            typer.Option(
                metavar="AGENT",
                help="Also drive this agent (e.g. heuristic) on the same map, drawn translucent.",
                show_default=False,
            ),
        ] = None,
        host: Host = "127.0.0.1",
        port: Port = 8080,
        seed: SessionSeed = None,
        time_limit: TimeLimit = None,
        lidar: Lidar = True,
    ) -> None:
        """Serve the recording page with an agent driving live; nothing is recorded.

        The HUD shows the agent's action as bars and its time against the heuristic driver's on the same
        map. Keys in the page (click the 3D view first): Space pauses, N goes to the next map, X restarts the
        episode; the speed and the ghost are in the panel. Several tabs may watch; the first one controls.
        Ctrl-C here ends it.
        """
        from demo_rl.cli.record import serve_page
        from demo_rl.record.config import RecorderConfig
        from demo_rl.record.recorder import Recorder

        config = RecorderConfig(
            out=None,
            agent=agent,
            vehicle=vehicle,
            map=map_spec,
            difficulty=difficulty,
            host=host,
            port=port,
            seed=seed,
            time_limit_s=time_limit,
            show_lidar=lidar,
            speed=speed,
            ghost=ghost,
        )

        def ready(rec: Recorder) -> None:
            typer.echo(f"watch page: {rec.url}")
            typer.echo("open it to start the agent; Space pauses, N next map, X restarts; Ctrl-C to quit")

        serve_page(config, ready)


__all__ = ["register"]
