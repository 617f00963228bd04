"""``demo-rl train RECIPE.yaml --out RUN``: a recipe from demos to a model in one command."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from demo_rl.cli.options import RunDir, SeedOrNone, SkipDamaged, apply_skip_damaged


def register(app: typer.Typer) -> None:
    """Add the ``train`` command to ``app``."""

    @app.command("train")
    def train_cmd(
        recipe: Annotated[Path, typer.Argument(metavar="RECIPE.yaml", help="Recipe file (pipelines/recipes/).")],
        out: RunDir,
        seed: SeedOrNone = None,
        skip_damaged: SkipDamaged = False,
    ) -> None:
        """Run a recipe: pretrain from its demos, fine-tune with PPO, evaluate the clone and the fine-tuned
        policy on the recipe's held-out maps; the model lands in RUN/model.zip (its card inside).

        Rerun with the same --out to resume. Without --seed the recipe's seed applies."""
        from demo_rl.ablate.recipe import train

        apply_skip_damaged(skip_damaged)
        summary = train(recipe, out, seed=seed, echo=typer.echo)
        start = summary.get("start_random_success_rate")
        maps = ", ".join(f"{m} {r['time_s']:.2f} s" if r["success"] else f"{m} DNF" for m, r in summary["maps"].items())
        clone = "" if start is None else f"clone {start:.0%} → "
        typer.echo(
            f"{out}/model.zip: held-out success {clone}{summary['random_success_rate']:.0%}; {maps} "
            f"({summary['wall_s'] / 60:.1f} min)"
        )
