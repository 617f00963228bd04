"""``demo-rl demos``: inspect, check and export demonstration files.

Commands: ``info FILE``, ``validate FILE``, ``export FILE --format minari --out DIR`` and
``generate --out FILE`` (scripted demonstrations, :func:`demo_rl.demos.generate.generate_demos`). Each body parses its
options and calls one function of :mod:`demo_rl.data` (imported inside the body, so ``demo-rl --help`` does
not import h5py). A :class:`~demo_rl.errors.DemoFileError` propagates to :func:`demo_rl.cli.app.main`, which
prints ``error: <message>`` and exits with code 1.
"""

from __future__ import annotations

import enum
import json
from dataclasses import asdict
from pathlib import Path
from typing import Annotated, Any

import typer

from demo_rl.cli.options import DEFAULT_VEHICLE, DemoFileOut, DifficultyOrNone, PerturbLevel, Seed, VehicleOption
from demo_rl.text import plural

app = typer.Typer(
    name="demos",
    help="Inspect, validate, export and generate demonstration (HDF5) files.",
    no_args_is_help=True,
)


class ExportFormat(enum.StrEnum):
    """Formats ``demos export`` can write."""

    minari = "minari"


FileArg = Annotated[
    Path, typer.Argument(metavar="FILE", help="A demo-rl demonstration file (.h5).", show_default=False)
]


@app.command("info")
def info_command(
    file: FileArg,
    as_json: Annotated[bool, typer.Option("--json", help="Print the statistics as JSON.")] = False,
) -> None:
    """Show episodes, steps, success rate, episode times, participants, drivers and maps of FILE."""
    from demo_rl.data import format_stats, load_demos, summarize

    demos = load_demos(file)
    stats = summarize(demos)
    if as_json:
        typer.echo(json.dumps({"file": str(file), "env_id": demos.metadata.env_id, **asdict(stats)}, indent=2))
    else:
        typer.echo(format_stats(demos, stats))


@app.command("validate")
def validate_command(file: FileArg) -> None:
    """Check FILE completely: print "OK: N episodes, M steps", or fail naming the first problem."""
    from demo_rl.data import validate

    demos = validate(file)
    skipped = (
        f" ({plural(demos.skipped_incomplete, 'unfinished episode')} of an interrupted write ignored)"
        if demos.skipped_incomplete
        else ""
    )
    typer.echo(f"OK: {plural(demos.num_episodes, 'episode')}, {plural(demos.num_steps, 'step')}{skipped}")


@app.command("export")
def export_command(
    file: FileArg,
    out: Annotated[
        Path,
        typer.Option("--out", help="Datasets root directory (point MINARI_DATASETS_PATH here).", show_default=False),
    ],
    fmt: Annotated[ExportFormat, typer.Option("--format", help="Output format.")] = ExportFormat.minari,
    dataset_id: Annotated[
        str | None,
        typer.Option("--dataset-id", help="Minari dataset id (namespace/)name-vN; default demo_rl/<Env>/<stem>-v0."),
    ] = None,
) -> None:
    """Export FILE as a Minari dataset (readable by minari.load_dataset) under DIR."""
    from demo_rl.data import export_minari, load_demos
    from demo_rl.data.minari_export import map_use

    assert fmt is ExportFormat.minari  # the only member; typer rejects anything else
    demos = load_demos(file)
    data_dir = export_minari(demos, out, dataset_id=dataset_id)
    dataset = data_dir.parent.relative_to(out).as_posix()
    typer.echo(f"exported {file} to {data_dir}")
    maps = map_use(demos)
    typer.echo(("" if maps.shared is not None else "note: ") + maps.describe(demos.num_episodes))
    typer.echo(f"load with: MINARI_DATASETS_PATH={out} python -c \"import minari; minari.load_dataset('{dataset}')\"")


class DriverChoice(enum.StrEnum):
    """Scripted drivers ``demos generate`` can use (:data:`demo_rl.agents.SCRIPTED_DRIVERS`)."""

    heuristic = "heuristic"
    reference = "reference"
    human_model = "human-model"


DriverOption = Annotated[
    DriverChoice,
    typer.Option(help="Scripted driver; human-model is the keyboard driver with a person's imperfections."),
]
DriverConfigOption = Annotated[
    Path | None,
    typer.Option(
        "--driver-config",
        metavar="FILE.yaml",
        help="Settings of the human-model driver (only): a YAML file of HumanModelConfig keys, i.e. "
        "reaction_delay_s, cruise_factor, min_hold_s, throttle_hold_s, late_brake_prob, late_brake_s, seed.",
        show_default=False,
    ),
]
FixedMapOption = Annotated[
    str | None,
    typer.Option(
        "--map",
        metavar="NAME|PATH",
        help="A fixed map instead of random ones: built-in A–C or a map JSON file (never D or E).",
        show_default=False,
    ),
]
QuantiseOption = Annotated[
    bool | None,
    typer.Option(
        "--quantise/--no-quantise",
        help="Keyboard-like -1/0/+1 actions per axis, with the key states a keyboard would have held "
        "(default: no, except for human-model, which is always quantised).",
        show_default=False,
    ),
]
OnlySuccessOption = Annotated[
    bool,
    typer.Option(
        "--only-success/--keep-failures",
        help="Write only successful episodes (retrying failures with the next seed), or failed ones too.",
    ),
]
ParticipantOption = Annotated[
    str | None,
    typer.Option(
        help="The participant stored with every episode (default: heuristic; human-model for that driver).",
        show_default=False,
    ),
]
InPlaceOption = Annotated[
    bool,
    typer.Option(
        "--in-place",
        help="Commit episodes in place, not through a renamed copy: faster for thousands of episodes, "
        "but a kill during a commit can damage FILE.",
    ),
]


@app.command("generate")
def generate_command(
    out: DemoFileOut,
    driver: DriverOption = DriverChoice.heuristic,
    driver_config: DriverConfigOption = None,
    vehicle: VehicleOption = DEFAULT_VEHICLE,
    episodes: Annotated[int, typer.Option(min=1, metavar="N", help="Episodes to write.")] = 10,
    difficulty: DifficultyOrNone = None,
    map_spec: FixedMapOption = None,
    seed: Seed = 0,
    quantise: QuantiseOption = None,
    only_success: OnlySuccessOption = True,
    max_retries: Annotated[
        int, typer.Option(min=1, help="With --only-success: give up after this many failed attempts in a row.")
    ] = 20,
    participant: ParticipantOption = None,
    infos: Annotated[
        bool,
        typer.Option("--infos/--no-infos", help="Also store the recorder's per-step infos (about doubles the size)."),
    ] = False,
    append: Annotated[
        bool, typer.Option("--append", help="Add the episodes to an existing FILE made with the same settings.")
    ] = False,
    in_place: InPlaceOption = False,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")] = True,
    perturb: PerturbLevel = 0.0,
) -> None:
    """Drive scripted episodes (heuristic driver or human model) and write them as a demo file in the recorder's
    format.

    FILE is refused if it exists, unless --append. Random maps (one per episode) have difficulty 0.5 unless
    --difficulty is given. Attempt j uses the map and reset seed S+j of --seed S; demo seeds stay below
    10,000,000 (the evaluation maps' seeds start there).
    """
    from demo_rl.demos.generate import generate_demos
    from demo_rl.errors import DemoRLError

    summary = generate_demos(
        out,
        vehicle=vehicle,
        episodes=episodes,
        difficulty=difficulty,
        seed=seed,
        quantise=quantise,
        map_spec=map_spec,
        only_success=only_success,
        max_retries=max_retries,
        driver=driver.value,
        driver_config=_human_config(driver, driver_config),
        participant=participant,
        infos=infos,
        append=append,
        atomic=not in_place,
        progress=progress,
        perturb=perturb,
    )
    typer.echo(summary.describe())
    if not summary.complete:
        raise DemoRLError(
            f"only {summary.episodes} of {episodes} episodes succeeded: gave up after {max_retries} failed attempts "
            "in a row (the episodes written are in the file; --keep-failures writes failed ones too)"
        )


def _human_config(driver: DriverChoice, path: Path | None) -> Any:
    """The human model's settings from ``--driver-config`` (``None`` without it)."""
    if path is None:
        return None
    from demo_rl.config import from_dict, load_yaml
    from demo_rl.drivers.human import HumanModelConfig
    from demo_rl.errors import ConfigError

    if driver is not DriverChoice.human_model:
        raise ConfigError(f"--driver-config sets the human model; use it with --driver {DriverChoice.human_model}")
    return from_dict(HumanModelConfig, load_yaml(path), where=str(path))


def register(parent: typer.Typer) -> None:
    """Add the ``demos`` command group to the top-level app."""
    parent.add_typer(app, name="demos")


__all__ = ["app", "register"]
