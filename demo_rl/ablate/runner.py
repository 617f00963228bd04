"""Running the cells of an ablation: in this process, in a local process pool, or as Ray tasks.

Cells are independent; each writes only its own folder, so any backend can run them in any order and an
interrupted ablation resumes by skipping finished cells. Workers are separate processes (one torch thread
each) because PPO's envs and updates are single-threaded Python.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from demo_rl.ablate.cell import Cell, run_cell
from demo_rl.ablate.spec import Pipeline, load_pipeline
from demo_rl.errors import ConfigError


def _run_one(pipeline_path: str, cell_dir: str, arm_name: str, seed: int) -> dict[str, Any]:
    """Top-level (picklable) entry point of a worker: reload the pipeline and run one cell."""
    from demo_rl.ablate.spec import expand_arms

    pipe = load_pipeline(pipeline_path)
    arm = next(a for a in expand_arms(pipe) if a.name == arm_name)
    return run_cell(pipe, Cell(arm, seed, Path(cell_dir)), echo=lambda s: None)


def run_cells(
    pipeline_path: str | Path,
    pipe: Pipeline,
    todo: list[Cell],
    *,
    backend: str = "local",
    workers: int = 1,
    address: str | None = None,
    echo: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Run ``todo`` with the chosen backend; returns the cell summaries in completion order."""
    path = str(Path(pipeline_path).resolve())
    args = [(path, str(c.dir.resolve()), c.arm.name, c.seed) for c in todo]
    results: list[dict[str, Any]] = []
    if not todo:
        return results
    if backend == "local" and workers <= 1:
        for c in todo:
            echo(f"running {c.key}")
            results.append(run_cell(pipe, c, echo=lambda s: None))
            echo(f"finished {c.key}: held-out success {results[-1]['random_success_rate']:.2f}")
        return results
    if backend == "local":
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(_run_one, *a): a for a in args}
            for fut in as_completed(futures):
                res = fut.result()
                results.append(res)
                echo(f"finished {res['arm']}/seed_{res['seed']}: held-out success {res['random_success_rate']:.2f}")
        return results
    if backend == "ray":
        try:
            import ray
        except ImportError:
            raise ConfigError("--backend ray needs Ray: pip install 'demo-rl[ray]'") from None
        started = False
        if not ray.is_initialized():
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
            started = True
        try:
            remote = ray.remote(num_cpus=1)(_run_one)
            refs = [remote.remote(*a) for a in args]
            pending = list(refs)
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                res = ray.get(ready[0])
                results.append(res)
                echo(f"finished {res['arm']}/seed_{res['seed']}: held-out success {res['random_success_rate']:.2f}")
        finally:
            if started:
                ray.shutdown()
        return results
    raise ConfigError(f"--backend must be local or ray, got {backend!r}")
