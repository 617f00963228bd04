"""``demo-rl pretrain``: behaviour cloning or GAIL from demo files, DAgger with an expert, or HG-DAgger."""

from __future__ import annotations

import enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, cast

import typer

from demo_rl.cli.options import (
    DEFAULT_VEHICLE,
    SeedOrNone,
    SkipDamaged,
    TrustModel,
    VehicleOption,
    apply_input_options,
    init_observation,
)

if TYPE_CHECKING:
    from demo_rl.pretrain.base import PretrainMethod


def method_enum() -> type[enum.StrEnum]:
    """``--method``'s choices: the methods registered when the CLI is built (:mod:`demo_rl.pretrain.methods`)."""
    from demo_rl.pretrain.methods import method_names

    members = {n.replace("+", "_").replace("-", "_"): n for n in method_names()}
    return cast("type[enum.StrEnum]", enum.StrEnum("Method", members))


Method = method_enum()


def method_help() -> str:
    """``--method``'s help: the registered methods' names."""
    from demo_rl.pretrain.methods import method_names

    return f"{', '.join(method_names())} (the registered methods: docs/pretraining.md)."


def with_method_options(
    raw: dict[str, Any], method: PretrainMethod, values: dict[str, str | None], config: Path | None
) -> dict[str, Any]:
    """``raw`` with ``--expert`` / ``--init`` (those given) in ``method``'s config section; a ConfigError if the
    method does not take one of them."""
    from demo_rl.errors import ConfigError
    from demo_rl.pretrain.methods import methods_with

    for option, value in values.items():
        if value is None:
            continue
        if option not in method.options or method.section is None:
            names = " or ".join(methods_with(option))
            what = (
                f"the labelling expert of --method {names}"
                if option == "expert"
                else f"the policy --method {names} starts from"
            )
            raise ConfigError(f"--{option} is {what}")
        section = raw.get(method.section) or {}
        if not isinstance(section, dict):
            raise ConfigError(f"{config}: {method.section} must be a mapping of {method.name} settings")
        raw = {**raw, method.section: {**section, option: value}}
    return raw


def register(app: typer.Typer) -> None:
    """Add the ``pretrain`` command to ``app``."""

    @app.command("pretrain")
    def pretrain_cmd(
        out: Annotated[Path, typer.Option("--out", help="Run folder to write.")],
        demos: Annotated[
            list[Path] | None,
            typer.Option(
                "--demos", help="Demo HDF5 files (repeat; optional for dagger; hg-dagger: record --assist files)."
            ),
        ] = None,
        method_choice: Annotated[
            Method,  # type: ignore[valid-type]
            typer.Option("--method", metavar="METHOD", help=method_help()),
        ] = Method("bc"),  # noqa: B008 (an enum member, not a call at each use)
        vehicle_choice: VehicleOption = DEFAULT_VEHICLE,
        config: Annotated[
            Path | None,
            typer.Option(metavar="FILE.yaml", help="Settings file (keys: see above).", show_default=False),
        ] = None,
        seed: SeedOrNone = None,
        gail_steps: Annotated[
            int | None,
            typer.Option(
                "--gail-steps",
                help="GAIL generator env steps (default 200,000, or total_timesteps under gail in the config file).",
                show_default=False,
            ),
        ] = None,
        expert: Annotated[
            str | None,
            typer.Option(help="DAgger's expert: heuristic, or a model / ensemble zip or run folder to distil."),
        ] = None,
        init: Annotated[
            str | None,
            typer.Option(metavar="MODEL", help="HG-DAgger: the policy the person corrected.", show_default=False),
        ] = None,
        original_demos: Annotated[
            list[Path] | None,
            typer.Option("--original-demos", help="HG-DAgger: demos to train on with the corrections (repeat)."),
        ] = None,
        progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show progress bars.")] = True,
        trust_model: TrustModel = False,
        skip_damaged: SkipDamaged = False,
    ) -> None:
        """Pretrain a policy from demos by BC, GAIL, BC then GAIL, or DAgger (an expert labels the learner's states).

        DAgger's expert is the heuristic driver, or a trained agent (distillation). HG-DAgger trains the
        --init policy on the steps a person drove in record --assist files (--demos), with --original-demos if
        given; meta.json lists the files and their intervention steps.

        --config takes a YAML file of PretrainConfig settings (demo_rl/pretrain/config.py). Its top-level keys
        are method, vehicle, seed, ppo, observation, bc, gail, dagger, hg_dagger and eval_maps, each
        section with the fields of its dataclass, e.g. "bc: {epochs: 20, batch_size: 128}" or "gail:
        {total_timesteps: 100000, reward: mixed}". Unknown keys are an error; the options override the file.
        """
        apply_input_options(trust_model, skip_damaged)
        import dataclasses

        from demo_rl.cli.checks import at_least
        from demo_rl.config import from_dict, load_yaml
        from demo_rl.pretrain.config import PretrainConfig
        from demo_rl.pretrain.methods import get_method
        from demo_rl.pretrain.run import pretrain
        from demo_rl.vehicles import spec_for

        at_least("--gail-steps", gail_steps, 1)
        at_least("--seed", seed, 0)
        method, vehicle = str(method_choice), vehicle_choice
        spec_for(vehicle)
        chosen = get_method(method)
        raw = load_yaml(config) if config is not None else {}
        # The options join the file's settings before the config is built, so that its checks see the vehicle.
        raw = {**raw, "method": method, "vehicle": vehicle, **({"seed": seed} if seed is not None else {})}
        raw = with_method_options(raw, chosen, {"expert": expert, "init": init}, config)
        cfg = from_dict(PretrainConfig, raw, where=str(config or "pretrain config"))
        observation = init_observation(init, raw, cfg.observation)  # HG-DAgger's student observes what --init does
        if observation is not None:
            cfg = dataclasses.replace(cfg, observation=observation)
        if gail_steps is not None:
            cfg = dataclasses.replace(cfg, gail=dataclasses.replace(cfg.gail, total_timesteps=gail_steps))
        path = pretrain(
            cfg, demos or [], out, progress_bar=progress, echo=typer.echo, original_demos=original_demos or []
        )
        from demo_rl.cli.outputs import PRETRAIN_OUTPUTS, describe_outputs

        typer.echo(f"wrote {path} (the pretrained policy)")
        for line in describe_outputs(path.parent, PRETRAIN_OUTPUTS):
            typer.echo(line)
