"""``demo-rl bench``: speed benchmarks (env steps/s; training throughput)."""

from __future__ import annotations

from typing import Annotated

import typer

app = typer.Typer(help="Speed benchmarks.", no_args_is_help=True)


@app.command("env")
def bench_env(
    steps: Annotated[int, typer.Option(help="Env steps per measurement.")] = 3000,
    repeats: Annotated[int, typer.Option(help="Alternating repeats; the best of each is reported.")] = 3,
    seed: Annotated[int, typer.Option(help="Seed of the benchmark maps and actions.")] = 0,
) -> None:
    """Env steps/s for car and drone on 20/60/150-obstacle maps, beside a reference loop, in one run."""
    from demo_rl.bench.env_speed import run_env_benchmark

    run_env_benchmark(steps=steps, repeats=repeats, seed=seed, echo=typer.echo)
