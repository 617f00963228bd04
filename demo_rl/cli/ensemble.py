"""``demo-rl ensemble``: combine trained policies of one recipe into one agent that votes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from demo_rl.cli.options import TrustModel, apply_trust_model


def ensemble_command(
    members: Annotated[
        list[Path],
        typer.Argument(metavar="MEMBER", help="Model zips of one vehicle and observation, or their run folders."),
    ],
    out: Annotated[Path, typer.Option("--out", help="The ensemble zip to write.")],
    force: Annotated[bool, typer.Option("--force", help="Overwrite --out if it exists.")] = False,
    trust_model: TrustModel = False,
) -> None:
    """Write an ensemble zip of MEMBER.zip files that vote on every action.

    Evaluate it with: demo-rl evaluate --agent OUT.
    """
    apply_trust_model(trust_model)
    from demo_rl.errors import ConfigError
    from demo_rl.policies.ensemble import build_ensemble

    if out.exists() and not force:
        raise ConfigError(f"{out} exists (pass --force to overwrite it)")
    if out.suffix.lower() != ".zip":
        raise ConfigError(f"{out}: the ensemble file must end in .zip")
    ensemble = build_ensemble(members, out)
    typer.echo(f"wrote {out}: {len(ensemble.members)} members that vote")


def register(app: typer.Typer) -> None:
    """Add the ``ensemble`` command to the top-level app."""
    app.command("ensemble")(ensemble_command)
