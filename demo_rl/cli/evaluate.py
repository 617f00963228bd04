"""``demo-rl evaluate``: completion times of agents on named and random maps, against the lower bound and the
reference."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from demo_rl.cli.checks import output_folder
from demo_rl.cli.options import (
    DEFAULT_DIFFICULTY,
    DEFAULT_VEHICLE,
    Difficulty,
    Seed,
    TrustModel,
    VehicleOption,
    apply_trust_model,
)
from demo_rl.text import plural

if TYPE_CHECKING:
    from demo_rl.evaluate import EpisodeRecord, EvaluationConfig, EvaluationResult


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
    vehicle: VehicleOption = DEFAULT_VEHICLE,
    maps: Annotated[
        str | None,
        typer.Option(
            "--maps",
            help="Comma-separated built-in maps (A–E) or map JSON files. Default: A,B,C,D,E unless --random is given.",
            show_default=False,
        ),
    ] = None,
    random_maps: Annotated[int, typer.Option("--random", help="Also evaluate on K random maps.")] = 0,
    difficulty: Difficulty = DEFAULT_DIFFICULTY,
    serpentines: Annotated[
        float, typer.Option("--serpentines", help="Share of the random maps that are serpentines (hairpins), 0–1.")
    ] = 0.0,
    episodes: Annotated[int, typer.Option("--episodes", help="Episodes per map and agent.")] = 1,
    seed: Seed = 0,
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
        typer.Option(
            "--plot",
            metavar="DIR",
            help="Write one path plot (PNG) per map and agent into this folder (made if needed).",
            show_default=False,
        ),
    ] = None,
    video_dir: Annotated[
        Path | None,
        typer.Option(
            "--video",
            metavar="DIR",
            help="Write one video (MP4) per episode into this folder (made if needed).",
            show_default=False,
        ),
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
    reference time.

    Random maps (--random K) use the seeds seed + 10,000,000 + i, apart from every training seed. --plot and
    --video take folders; a file name there (plot.png) or an existing file fails before the run.
    """
    apply_trust_model(trust_model)
    output_folder("--plot", plot_dir, "one PNG per map and agent")
    output_folder("--video", video_dir, "one MP4 per episode")
    from demo_rl.evaluate import EvaluationConfig, evaluate, format_table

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
    result = evaluate(config, progress=_progress(quiet), notice=lambda line: typer.echo(line, err=True))
    typer.echo(format_table(result.records, result.agents))
    _write_outputs(config, result, json_out)


def _progress(quiet: bool) -> Callable[[EpisodeRecord], None]:
    """The per-episode line on stderr (none with ``--quiet``)."""

    def progress(rec: EpisodeRecord) -> None:
        if not quiet:
            outcome = f"{rec.time_s:.2f} s" if rec.success else "DNF"
            typer.echo(f"{rec.agent} {rec.map} ep{rec.episode}: {outcome}, {plural(rec.collisions, 'crash')}", err=True)

    return progress


def _write_outputs(config: EvaluationConfig, result: EvaluationResult, json_out: Path | None) -> None:
    """Write the JSON records if asked, and say where the plots and videos went."""
    from demo_rl.evaluate import EVAL_SEED_OFFSET, write_json
    from demo_rl.runinfo import run_metadata

    if json_out is not None:
        meta = run_metadata(
            vehicle=config.vehicle,
            agents=dict(zip(result.agents, config.agents, strict=True)),
            maps=list(config.maps),
            random_maps=config.random_maps,
            difficulty=config.difficulty,
            serpentine_fraction=config.serpentine_fraction,
            episodes=config.episodes,
            seed=config.seed,
            eval_seed_offset=EVAL_SEED_OFFSET,
            unexpected_obstacles=config.unexpected_obstacles,
        )
        typer.echo(f"wrote {write_json(json_out, result.records, meta)}")
    if result.plots:
        typer.echo(f"wrote {plural(len(result.plots), 'plot')} to {config.plot_dir}/")
    if result.videos:
        typer.echo(f"wrote {plural(len(result.videos), 'video')} to {config.video_dir}/")


def register(app: typer.Typer) -> None:
    """Add the ``evaluate`` command to the top-level app."""
    app.command("evaluate")(evaluate_command)
