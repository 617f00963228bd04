"""``demo-rl demos``: inspect, check and export demonstration files.

Commands: ``info FILE``, ``validate FILE`` and ``export FILE --format minari --out DIR``. Each body parses its
options and calls one function of :mod:`demo_rl.data` (imported inside the body, so ``demo-rl --help`` does
not import h5py). A :class:`~demo_rl.errors.DemoFileError` propagates to :func:`demo_rl.cli.app.main`, which
prints ``error: <message>`` and exits with code 1.
"""

from __future__ import annotations

import enum
import json
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(
    name="demos",
    help="Inspect, validate and export demonstration (HDF5) files.",
    no_args_is_help=True,
)


class ExportFormat(enum.StrEnum):
    """Formats ``demos export`` can write."""

    minari = "minari"


FileArg = Annotated[Path, typer.Argument(help="A demo-rl demonstration file (.h5).", show_default=False)]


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
        f" ({demos.skipped_incomplete} unfinished episode(s) of an interrupted write ignored)"
        if demos.skipped_incomplete
        else ""
    )
    typer.echo(f"OK: {demos.num_episodes} episodes, {demos.num_steps} steps{skipped}")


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
    from demo_rl.data import export_minari

    assert fmt is ExportFormat.minari  # the only member; typer rejects anything else
    data_dir = export_minari(file, out, dataset_id=dataset_id)
    dataset = data_dir.parent.relative_to(out).as_posix()
    typer.echo(f"exported {file} to {data_dir}")
    typer.echo(f"load with: MINARI_DATASETS_PATH={out} python -c \"import minari; minari.load_dataset('{dataset}')\"")


# `demos generate` (scripted demonstrations from the heuristic drivers) goes here: define it with
# `@app.command("generate")` in this module, its body importing the generator from demo_rl.drivers or
# demo_rl.data.


def register(parent: typer.Typer) -> None:
    """Add the ``demos`` command group to the top-level app."""
    parent.add_typer(app, name="demos")


__all__ = ["app", "register"]
