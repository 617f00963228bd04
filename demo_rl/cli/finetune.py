"""``demo-rl finetune``: PPO under a curriculum, from scratch or from a pretrained policy."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from demo_rl.cli.options import (
    DEFAULT_VEHICLE,
    SeedOrNone,
    SkipDamaged,
    TrustModel,
    VehicleOption,
    apply_input_options,
)
from demo_rl.vehicles import vehicle_info


def register(app: typer.Typer) -> None:
    """Add the ``finetune`` command to ``app``."""

    @app.command("finetune")
    def finetune_cmd(
        out: Annotated[Path, typer.Option("--out", help="Run folder to write.")],
        vehicle_choice: VehicleOption = DEFAULT_VEHICLE,
        init: Annotated[
            str | None, typer.Option(help="Pretrain run folder or policy zip to start from (omit: from scratch).")
        ] = None,
        curriculum: Annotated[
            Path | None,
            typer.Option(
                metavar="FILE.yaml",
                help="Curriculum YAML; default: the vehicle's, car.yaml or drone.yaml in pipelines/curricula/.",
                show_default=False,
            ),
        ] = None,
        steps: Annotated[
            int | None,
            typer.Option(help="Total env steps (default 1,000,000, or the config file's steps).", show_default=False),
        ] = None,
        n_envs: Annotated[
            int | None,
            typer.Option(
                "--n-envs",
                help="Envs stepped together (default 16, or the config file's ppo.n_envs).",
                show_default=False,
            ),
        ] = None,
        seed: SeedOrNone = None,
        config: Annotated[
            Path | None,
            typer.Option(metavar="FILE.yaml", help="Settings file (keys: see above).", show_default=False),
        ] = None,
        demos: Annotated[
            list[Path] | None,
            typer.Option(help="Demo HDF5 files, or a DAgger run's dagger_data.npz, for the BC regulariser."),
        ] = None,
        difficulty: Annotated[
            float | None, typer.Option(help="Train at one fixed difficulty instead of a curriculum.")
        ] = None,
        resume: Annotated[
            bool,
            typer.Option(
                "--resume",
                help="Continue the run in --out from its last checkpoint, with its own settings, to its own total "
                "steps (--steps N: a new total, not below the steps done; a finished run is left as it is).",
            ),
        ] = False,
        max_minutes: Annotated[
            float | None,
            typer.Option("--max-minutes", help="Stop (and finalise) after this much total training time."),
        ] = None,
        progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")] = True,
        trust_model: TrustModel = False,
        skip_damaged: SkipDamaged = False,
    ) -> None:
        """Train with PPO under a curriculum of maze difficulty (pure self-training without --init).

        --config takes a YAML file of FinetuneConfig settings (demo_rl/finetune/config.py). Its top-level keys
        include vehicle, steps, seed, ppo, observation, env (the training envs' task: progress_reward,
        stall_timeout_s, stall_penalty, ...), warmup, regulariser, gail_reward, residual, checkpoint_every and the
        eval_* settings, each section with the fields of its dataclass, e.g. "ppo: {n_envs: 8, learning_rate:
        0.0001}". Unknown keys are an error; the options override
        the file.
        """
        apply_input_options(trust_model, skip_damaged)
        from demo_rl.cli.checks import at_least, fraction, positive
        from demo_rl.finetune.train import plan_resume

        at_least("--steps", steps, 1)
        at_least("--n-envs", n_envs, 1)
        at_most("--n-envs", n_envs)
        at_least("--seed", seed, 0)
        fraction("--difficulty", difficulty)
        positive("--max-minutes", max_minutes)
        if resume and (plan := plan_resume(out, steps)).finished:
            typer.echo(plan.line(out))
            return
        cfg, cur = _settings(vehicle_choice, config, init, steps, n_envs, seed, resume, curriculum, difficulty)
        demo_arrays = None
        if demos:
            from demo_rl.pretrain.dataset import load_demo_arrays

            demo_arrays = load_demo_arrays(demos, cfg.vehicle, cfg.observation)
        _train(cfg, cur, out, init, resume, steps, demo_arrays, progress, max_minutes)


def _train(
    cfg: Any,
    cur: Any,
    out: Path,
    init: str | None,
    resume: bool,
    steps: int | None,
    demos: Any,
    progress: bool,
    max_minutes: float | None,
) -> None:
    """Run :func:`~demo_rl.finetune.train.finetune` and say what it wrote."""
    from demo_rl.cli.outputs import FINETUNE_OUTPUTS, describe_outputs
    from demo_rl.finetune.train import finetune

    try:
        final = finetune(
            cfg,
            cur,
            out,
            init=init,
            resume=resume,
            steps=steps if resume else None,
            demos=demos,
            progress_bar=progress,
            echo=typer.echo,
            max_minutes=max_minutes,
        )
    except KeyboardInterrupt:  # (the run said where it stopped) the process ends with typer's exit code 130:
        import gc

        gc.freeze()  # the collector need not walk the run's objects at exit (6.4 s -> 0.8 s here)
        raise

    typer.echo(f"wrote {final} (the final model)")
    for line in describe_outputs(final.parent, FINETUNE_OUTPUTS):
        typer.echo(line)


def at_most(option: str, value: int | None) -> None:
    """``--n-envs`` within :data:`~demo_rl.finetune.config.MAX_N_ENVS` (one line, exit 1)."""
    from demo_rl.errors import ConfigError
    from demo_rl.finetune.config import MAX_N_ENVS

    if value is not None and value > MAX_N_ENVS:
        raise ConfigError(f"{option} must be at most {MAX_N_ENVS} (the envs step in one process), got {value}")


def _settings(
    vehicle: str,
    config: Path | None,
    init: str | None,
    steps: int | None,
    n_envs: int | None,
    seed: int | None,
    resume: bool,
    curriculum: Path | None,
    difficulty: float | None,
) -> tuple[Any, Any]:
    """The run's :class:`FinetuneConfig` (the file's, then the options) and its curriculum."""
    import dataclasses

    from demo_rl.cli.options import init_observation
    from demo_rl.config import from_dict, load_yaml, project_file
    from demo_rl.finetune.config import FinetuneConfig
    from demo_rl.finetune.curriculum import Curriculum
    from demo_rl.vehicles import spec_for

    spec_for(vehicle)
    raw = load_yaml(config) if config is not None else {}
    raw.setdefault("vehicle", vehicle)
    cfg = from_dict(FinetuneConfig, raw, where=str(config or "finetune config"))
    changes: dict[str, object] = {"vehicle": vehicle}
    if steps is not None:
        changes["steps"] = steps
    if seed is not None:
        changes["seed"] = seed
    if n_envs is not None:
        changes["ppo"] = dataclasses.replace(cfg.ppo, n_envs=n_envs)
    observation = None if resume else init_observation(init, raw, cfg.observation)
    if observation is not None:
        changes["observation"] = observation
    cfg = dataclasses.replace(cfg, **changes)  # type: ignore[arg-type]
    if difficulty is not None:
        return cfg, Curriculum.single(difficulty)
    path = curriculum or project_file(Path(vehicle_info(vehicle).curriculum))
    return cfg, Curriculum.from_yaml(path)
