"""``demo-rl evaluate``: completion times of agents on named and random maps, against the lower bound and the
reference."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from demo_rl.cli.choices import Vehicle
from demo_rl.cli.options import TrustModel, apply_trust_model


def evaluate_command(
    agent: Annotated[
        str,
        typer.Option(
            "--agent",
            metavar="NAME|ZIP|DIR",
            help="heuristic, heuristic-quantised, human-model (keyboard driving with a person's imperfections), "
            "reference (the map's near-time-optimal line, tracked), an SB3 model .zip (PPO), an ensemble .zip or a "
            "run folder.",
        ),
    ] = "heuristic",
    vehicle_choice: Annotated[Vehicle, typer.Option("--vehicle", help="Vehicle.")] = Vehicle.car,
    maps: Annotated[
        str | None,
        typer.Option(
            "--maps",
            help="Comma-separated built-in maps (A–E) or map JSON files. Default: A,B,C,D,E unless --random is given.",
            show_default=False,
        ),
    ] = None,
    random_maps: Annotated[int, typer.Option("--random", help="Also evaluate on K random maps.")] = 0,
    difficulty: Annotated[float, typer.Option("--difficulty", help="Difficulty of the random maps, 0–1.")] = 0.5,
    serpentines: Annotated[
        float, typer.Option("--serpentines", help="Share of the random maps that are serpentines (hairpins), 0–1.")
    ] = 0.0,
    episodes: Annotated[int, typer.Option("--episodes", help="Episodes per map and agent.")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Base seed (evaluation seeds are seed + 10,000,000 + i).")] = 0,
    unexpected: Annotated[
        int, typer.Option("--unexpected-obstacles", help="Obstacles dropped on the planned path at every reset.")
    ] = 0,
    compare: Annotated[
        list[str] | None,
        typer.Option("--compare", help="More agents side by side (repeat, or comma-separate).", show_default=False),
    ] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write the episode records and summaries here.", show_default=False)
    ] = None,
    plot_dir: Annotated[
        Path | None,
        typer.Option("--plot", help="Write one path plot (PNG) per map and agent here.", show_default=False),
    ] = None,
    video_dir: Annotated[
        Path | None,
        typer.Option("--video", help="Write one video (MP4) per episode here.", show_default=False),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No per-episode progress lines on stderr.")] = False,
    trust_model: TrustModel = False,
    no_reference: Annotated[
        bool,
        typer.Option(
            "--no-reference",
            help="Leave out each map's reference time (×REF; otherwise solved once per map, then cached).",
        ),
    ] = False,
) -> None:
    """Run agents on maps and print completion times, success rates and the ratios to the lower bound and to the
    reference time."""
    apply_trust_model(trust_model)
    from demo_rl.evaluate import (
        EVAL_SEED_OFFSET,
        EpisodeRecord,
        EvaluationConfig,
        evaluate,
        format_table,
        write_json,
    )
    from demo_rl.runinfo import run_metadata

    vehicle = vehicle_choice.value
    agents = (agent, *(a.strip() for c in (compare or ()) for a in c.split(",") if a.strip()))
    if maps is None:
        map_list: tuple[str, ...] = () if random_maps else ("A", "B", "C", "D", "E")
    else:
        map_list = tuple(m.strip() for m in maps.split(",") if m.strip())
    config = EvaluationConfig(
        vehicle=vehicle,
        agents=agents,
        maps=map_list,
        random_maps=random_maps,
        difficulty=difficulty,
        serpentine_fraction=serpentines,
        episodes=episodes,
        seed=seed,
        unexpected_obstacles=unexpected,
        plot_dir=plot_dir,
        video_dir=video_dir,
        references=not no_reference,
    )

    def progress(rec: EpisodeRecord) -> None:
        if not quiet:
            outcome = f"{rec.time_s:.2f} s" if rec.success else "DNF"
            typer.echo(f"{rec.agent} {rec.map} ep{rec.episode}: {outcome}, {rec.collisions} crashes", err=True)

    result = evaluate(config, progress=progress, notice=lambda line: typer.echo(line, err=True))
    typer.echo(format_table(result.records, result.agents))
    if json_out is not None:
        meta = run_metadata(
            vehicle=vehicle,
            agents=dict(zip(result.agents, agents, strict=True)),
            maps=list(map_list),
            random_maps=random_maps,
            difficulty=difficulty,
            serpentine_fraction=serpentines,
            episodes=episodes,
            seed=seed,
            eval_seed_offset=EVAL_SEED_OFFSET,
            unexpected_obstacles=unexpected,
        )
        typer.echo(f"wrote {write_json(json_out, result.records, meta)}")
    if result.plots:
        typer.echo(f"wrote {len(result.plots)} plots to {plot_dir}")
    if result.videos:
        typer.echo(f"wrote {len(result.videos)} videos to {video_dir}")


def register(app: typer.Typer) -> None:
    """Add the ``evaluate`` command to the top-level app."""
    app.command("evaluate")(evaluate_command)
