"""``demo-rl bench``: speed benchmarks (env steps/s; training throughput) and the per-map reference figures."""

from __future__ import annotations

from typing import Annotated

import typer

from demo_rl.cli.options import DEFAULT_VEHICLE, Difficulty, Seed, VehicleOption, VehicleOrAllOption

app = typer.Typer(help="Speed benchmarks.", no_args_is_help=True)


@app.command("env")
def bench_env(
    steps: Annotated[int, typer.Option(help="Env steps per measurement.")] = 3000,
    repeats: Annotated[int, typer.Option(help="Alternating repeats; the best of each is reported.")] = 3,
    seed: Seed = 0,
) -> None:
    """Env steps/s for car and drone on 20/60/150-obstacle maps, beside a reference loop, in one run (--seed
    seeds the benchmark maps and actions)."""
    from demo_rl.bench.env_speed import run_env_benchmark
    from demo_rl.cli.checks import at_least

    at_least("--steps", steps, 1)
    at_least("--repeats", repeats, 1)

    run_env_benchmark(steps=steps, repeats=repeats, seed=seed, echo=typer.echo)


@app.command("train")
def bench_train(
    steps: Annotated[int, typer.Option(help="Env steps per measurement.")] = 50_000,
    repeats: Annotated[int, typer.Option(help="Alternating repeats; the best of each is reported.")] = 2,
    vehicle: VehicleOption = DEFAULT_VEHICLE,
    difficulty: Difficulty = 0.1,
    learning_steps: Annotated[
        int, typer.Option(help="Also train both this many steps and compare success on held-out maps (0: skip).")
    ] = 0,
    learning_seeds: Annotated[int, typer.Option(help="Seeds of the learning comparison (mean reported).")] = 3,
    seed: Seed = 0,
) -> None:
    """End-to-end PPO env steps/s of the default fine-tuning configuration beside SB3's defaults, in one run
    (easy random maps by default: --difficulty 0.1)."""
    from demo_rl.bench.train_speed import run_train_benchmark
    from demo_rl.cli.checks import at_least
    from demo_rl.vehicles import spec_for

    at_least("--steps", steps, 1)
    at_least("--repeats", repeats, 1)
    at_least("--learning-steps", learning_steps, 0)
    at_least("--learning-seeds", learning_seeds, 1)
    spec_for(vehicle)
    run_train_benchmark(
        steps=steps,
        repeats=repeats,
        vehicle=vehicle,
        difficulty=difficulty,
        seed=seed,
        learning_steps=learning_steps,
        learning_seeds=learning_seeds,
        echo=typer.echo,
    )


@app.command("eval")
def bench_eval(
    model: Annotated[str, typer.Option(help="The model to evaluate (a zip), beside a fresh PPO policy.")] = (
        "models/car.zip"
    ),
    maps: Annotated[int, typer.Option(help="Held-out random maps.")] = 100,
    difficulty: Annotated[float, typer.Option(help="Their difficulty.")] = 1.0,
    seed: Seed = 20_000_000,
    fresh: Annotated[bool, typer.Option("--fresh/--no-fresh", help="Also time a fresh (failing) PPO policy.")] = True,
    workers: Annotated[
        int, typer.Option(help="Processes of the batched evaluator (0: the available cores; the loop runs in one).")
    ] = 0,
) -> None:
    """The batched evaluator against the one-at-a-time loop on the same held-out maps, for a model and a fresh
    (failing) PPO policy, in one run: wall times and their ratio. --seed is the first seed of the held-out maps
    (drawn at reset, as ablations draw theirs)."""
    from demo_rl.bench.eval_speed import run_eval_benchmark
    from demo_rl.cli.checks import at_least, fraction

    at_least("--maps", maps, 1)
    at_least("--seed", seed, 0)
    fraction("--difficulty", difficulty)
    at_least("--workers", workers, 0)
    run_eval_benchmark(model, maps, difficulty, seed, fresh=fresh, workers=workers or None, echo=typer.echo)


@app.command("agents")
def bench_agents(
    steps: Annotated[int, typer.Option(help="Most env steps per map and agent.")] = 1000,
    maps: Annotated[str, typer.Option(metavar="A,B,C", help="Built-in maps to drive, comma-separated.")] = "A,B,C",
) -> None:
    """Inference time per step of each shipped agent (and the heuristic), beside the env step and the 50 ms tick
    of the recording page's loop."""
    from demo_rl.bench.agent_speed import run_agent_benchmark
    from demo_rl.cli.checks import at_least

    at_least("--steps", steps, 1)
    run_agent_benchmark(maps=[m.strip() for m in maps.split(",") if m.strip()], steps=steps, echo=typer.echo)


@app.command("references")
def bench_references(
    vehicle: VehicleOrAllOption = "all",
    random_maps: Annotated[int, typer.Option("--random", help="Also K evaluation random maps.")] = 0,
    difficulty: Difficulty = 1.0,
    builtin: Annotated[bool, typer.Option("--builtin/--no-builtin", help="Include the built-in maps A–E.")] = True,
    seed: Seed = 0,
    agent: Annotated[
        list[str] | None, typer.Option("--agent", help="Agents to time beside the reference (repeat).")
    ] = None,
) -> None:
    """Per map: old and new lower bound, the optimiser's and the tracked reference time, agents' times, build time
    and IPOPT iterations (references built afresh, not from the cache). The random maps are evaluate's for the
    same --seed, at the hardest difficulty by default."""
    from demo_rl.bench.references import run_reference_benchmark
    from demo_rl.cli.checks import at_least
    from demo_rl.vehicles import VEHICLES

    at_least("--random", random_maps, 0)
    vehicles = VEHICLES if vehicle == "all" else (vehicle,)
    run_reference_benchmark(
        vehicles,
        builtin=builtin,
        random_maps=random_maps,
        difficulty=difficulty,
        seed=seed,
        agents=tuple(agent or ("heuristic",)),
        echo=typer.echo,
    )
