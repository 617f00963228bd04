"""``demo-rl pretrain``: behaviour cloning or GAIL from demo files, or DAgger with the heuristic expert."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    """Add the ``pretrain`` command to ``app``."""

    @app.command("pretrain")
    def pretrain_cmd(
        out: Annotated[Path, typer.Option("--out", help="Run folder to write.")],
        demos: Annotated[
            list[Path] | None,
            typer.Option("--demos", help="Demo HDF5 files (repeat or list; optional for dagger)."),
        ] = None,
        method: Annotated[str, typer.Option(help="bc, gail, bc+gail or dagger.")] = "bc",
        vehicle: Annotated[str, typer.Option(help="car or drone.")] = "car",
        config: Annotated[
            Path | None, typer.Option(help="PretrainConfig YAML (e.g. pipelines/pretrain/bc.yaml).")
        ] = None,
        seed: Annotated[int | None, typer.Option(help="Seed.")] = None,
        gail_steps: Annotated[int | None, typer.Option("--gail-steps", help="GAIL generator env steps.")] = None,
        expert: Annotated[
            str | None,
            typer.Option(help="DAgger's expert: heuristic, or a model / ensemble zip or run folder to distil."),
        ] = None,
        progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show progress bars.")] = True,
    ) -> None:
        """Pretrain a policy from demos by BC, GAIL or BC then GAIL, or by DAgger with the heuristic expert or a
        trained agent as the expert (distillation)."""
        import dataclasses

        from demo_rl.cli.checks import at_least
        from demo_rl.config import from_dict, load_yaml
        from demo_rl.errors import ConfigError
        from demo_rl.pretrain.config import METHODS, PretrainConfig
        from demo_rl.pretrain.run import pretrain
        from demo_rl.vehicles import spec_for

        at_least("--gail-steps", gail_steps, 1)
        at_least("--seed", seed, 0)
        spec_for(vehicle)
        if method not in METHODS:
            raise ConfigError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
        raw = load_yaml(config) if config is not None else {}
        # The options join the file's settings before the config is built, so that its checks see the vehicle.
        raw = {**raw, "method": method, "vehicle": vehicle, **({"seed": seed} if seed is not None else {})}
        if expert is not None:
            if method != "dagger":
                raise ConfigError("--expert is DAgger's labelling expert; use it with --method dagger")
            dagger = raw.get("dagger") or {}
            if not isinstance(dagger, dict):
                raise ConfigError(f"{config}: dagger must be a mapping of DAgger settings")
            raw = {**raw, "dagger": {**dagger, "expert": expert}}
        cfg = from_dict(PretrainConfig, raw, where=str(config or "pretrain config"))
        if gail_steps is not None:
            cfg = dataclasses.replace(cfg, gail=dataclasses.replace(cfg.gail, total_timesteps=gail_steps))
        path = pretrain(cfg, demos or [], out, progress_bar=progress, echo=typer.echo)
        typer.echo(f"wrote {path}")
