"""``demo-rl ablate``: run an ablation pipeline, or ``demo-rl ablate report RUNS_DIR``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from demo_rl.cli.choices import Backend
from demo_rl.cli.options import SkipDamaged, apply_skip_damaged


def register(app: typer.Typer) -> None:
    """Add the ``ablate`` command to ``app``."""

    @app.command("ablate")
    def ablate_cmd(
        target: Annotated[str, typer.Argument(metavar="PIPELINE.yaml | report", help="Pipeline file, or 'report'.")],
        runs_dir: Annotated[
            Path | None, typer.Argument(metavar="RUNS_DIR", help="With 'report': the run folder.")
        ] = None,
        out: Annotated[Path | None, typer.Option("--out", help="Run folder of the ablation.")] = None,
        backend: Annotated[Backend, typer.Option(help="local: a process pool; ray: a Ray cluster.")] = Backend.local,
        workers: Annotated[int, typer.Option(help="Cells run at once.")] = 1,
        address: Annotated[str | None, typer.Option(help="Ray cluster address (default: start a local Ray).")] = None,
        dry_run: Annotated[bool, typer.Option("--dry-run", help="List the cells and exit.")] = False,
        skip_damaged: SkipDamaged = False,
    ) -> None:
        """Run every (arm, seed) cell of an ablation (finished cells are skipped) and write the report."""
        from demo_rl.cli.checks import at_least
        from demo_rl.errors import ConfigError

        apply_skip_damaged(skip_damaged, propagate=True)  # the cells run in worker processes
        at_least("--workers", workers, 1)
        if target == "report":
            if runs_dir is None:
                raise ConfigError("usage: demo-rl ablate report RUNS_DIR")
            from demo_rl.ablate.report import write_report

            typer.echo(f"wrote {write_report(runs_dir)}")
            return
        if out is None and not dry_run:
            raise ConfigError("--out RUNS_DIR is required")
        from demo_rl.ablate.pipeline import ablate

        ablate(
            target,
            out or Path("."),
            backend=backend.value,
            workers=workers,
            address=address,
            dry_run=dry_run,
            echo=typer.echo,
        )
