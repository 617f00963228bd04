"""Running the cells of an ablation: in this process, in a local process pool, or as Ray tasks.

Cells are independent; each writes only its own folder, so any backend can run them in any order and an
interrupted ablation resumes by skipping finished cells. Workers are separate processes (one torch thread
each) because PPO's envs and updates are single-threaded Python.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from demo_rl.ablate.cell import Cell, run_cell
from demo_rl.ablate.spec import Pipeline
from demo_rl.errors import CellError, ConfigError


def _run_one(pipe: Pipeline, cell_dir: str, arm_name: str, seed: int) -> dict[str, Any]:
    """Top-level (picklable) entry point of a worker: run one cell of ``pipe``.

    The worker gets the pipeline as loaded when the ablation started (not its file): editing the file during a
    run cannot change the cells still to run, and Ray workers on other machines need no copy of it. A failing
    cell returns an ``error`` entry instead of stopping the other cells.
    """
    from demo_rl.ablate.spec import expand_arms

    arm = next(a for a in expand_arms(pipe) if a.name == arm_name)
    try:
        return run_cell(pipe, Cell(arm, seed, Path(cell_dir)), echo=lambda s: None)
    except Exception as exc:  # reported per cell; the ablation goes on and fails at the end
        return {"arm": arm_name, "seed": seed, "error": f"{type(exc).__name__}: {exc}"}


def _report(res: dict[str, Any], echo: Callable[[str], None]) -> None:
    if "error" in res:
        echo(f"FAILED {res['arm']}/seed_{res['seed']}: {res['error']}")
    else:
        echo(f"finished {res['arm']}/seed_{res['seed']}: held-out success {res['random_success_rate']:.2f}")


def run_cells(
    pipe: Pipeline,
    todo: list[Cell],
    *,
    backend: str = "local",
    workers: int = 1,
    address: str | None = None,
    echo: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Run ``todo`` with the chosen backend; returns the cell summaries in completion order.

    Raises:
        CellError: after all cells ran, if any failed (the others' results are on disk).
    """
    args = [(pipe, str(c.dir.resolve()), c.arm.name, c.seed) for c in todo]
    results: list[dict[str, Any]] = []
    if not todo:
        return results
    if backend == "local" and workers <= 1:
        for a in args:
            echo(f"running {a[2]}/seed_{a[3]}")
            results.append(_run_one(*a))
            _report(results[-1], echo)
        return _check(results)
    if backend == "local":
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        ctx, me = mp.get_context("spawn"), os.getpid()
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=exit_with_parent, initargs=(me,)) as pool:
            futures = {pool.submit(_run_one, *a): a for a in args}
            for fut in as_completed(futures):
                results.append(fut.result())
                _report(results[-1], echo)
        return _check(results)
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
                start_local_ray(workers)
            started = True
        try:
            remote = ray.remote(num_cpus=1)(_run_one)
            refs = [remote.remote(*a) for a in args]
            pending = list(refs)
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                results.append(ray.get(ready[0]))
                _report(results[-1], echo)
        finally:
            if started:
                ray.shutdown()
        return _check(results)
    raise ConfigError(f"--backend must be local or ray, got {backend!r}")


def exit_with_parent(parent_pid: int, interval_s: float = 0.5) -> None:
    """Make this worker process exit as soon as ``parent_pid`` (the ``ablate`` process) is gone.

    A process pool's workers outlive a parent killed with SIGKILL (no cleanup runs) and would go on training their
    cells while the rerun that resumes the ablation trains the same cells: two processes writing one run folder.
    A daemon thread checks the parent every ``interval_s`` and ends the worker at once; its cell resumes from its
    last checkpoint like any interrupted cell.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(interval_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def start_local_ray(workers: int) -> None:
    """Start a one-machine Ray cluster with ``workers`` CPUs whose workers run at normal priority.

    Ray starts its workers at nice 15; on a machine shared with other jobs they then starve (here a one-cell run
    on 2 cores kept busy by two training jobs did not finish in 5 minutes, and took 37 s at nice 0). The cells
    are the job, so they get the priority a local process pool's workers have.
    """
    import ray

    ray.init(
        num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False, _system_config={"worker_niceness": 0}
    )


def _check(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    failed = [f"{r['arm']}/seed_{r['seed']}" for r in results if "error" in r]
    if failed:
        raise CellError(f"{len(failed)} of {len(results)} cells failed ({', '.join(failed)}); rerun to retry them")
    return results
