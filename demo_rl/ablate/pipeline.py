"""``ablate()``: expand a pipeline file into cells, skip finished ones, run the rest, write the report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from demo_rl.ablate.cell import cells
from demo_rl.ablate.spec import expand_arms, load_pipeline
from demo_rl.config import to_dict
from demo_rl.errors import ConfigError
from demo_rl.runinfo import run_metadata, write_json


def ablate(
    pipeline_path: str | Path,
    out: str | Path,
    *,
    backend: str = "local",
    workers: int = 1,
    address: str | None = None,
    dry_run: bool = False,
    echo: Callable[[str], None] = print,
) -> Path | None:
    """Run an ablation; returns the report path (None for a dry run)."""
    from demo_rl.ablate.report import write_report
    from demo_rl.ablate.runner import run_cells

    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend must be local or ray, got {backend!r}")
    pipe = load_pipeline(pipeline_path)
    arms = expand_arms(pipe)
    root = Path(out)
    all_cells = cells(pipe, arms, root)
    todo = [c for c in all_cells if not c.done()]
    if dry_run:
        for c in all_cells:
            pre = f"pretrain {c.arm.pretrain.get('method')}" if c.arm.pretrain else "no pretrain"
            cur = "curriculum" if c.arm.curriculum is not None else f"fixed difficulty {c.arm.difficulty}"
            echo(f"{'done ' if c.done() else 'todo '} {c.key}  ({pre}, {cur})")
        echo(f"{len(all_cells)} cells, {len(todo)} to run")
        return None
    root.mkdir(parents=True, exist_ok=True)
    spec = to_dict(pipe)
    spec["arms"] = [a.name for a in arms]
    spec["arm_specs"] = [to_dict(a) for a in arms]
    spec["baseline"] = pipe.baseline or next((a.name for a in arms if a.pretrain is None), arms[0].name)
    if pipe.factorial is not None:
        from demo_rl.ablate.factorial import fractional_design

        d = fractional_design([f.name for f in pipe.factorial.factors], pipe.factorial.resolution)
        spec["factorial"] = {
            "factors": list(d.factors),
            "matrix": d.matrix.tolist(),
            "resolution": d.resolution,
            "generators": {k: list(v) for k, v in d.generators.items()},
        }
    previous = root / "pipeline.json"
    if previous.exists():
        import json

        old = json.loads(previous.read_text())
        if {k: v for k, v in old.items() if k != "meta"} != spec:
            raise ConfigError(f"{root} holds an ablation of a different pipeline; choose another --out")
    spec["meta"] = run_metadata(pipeline_file=str(pipeline_path))
    if not previous.exists():
        write_json(previous, spec)
    echo(
        f"{len(all_cells)} cells ({len(arms)} arms, seeds {list(pipe.seeds)}), {len(todo)} to run, "
        f"backend {backend}, {workers} worker(s)"
    )
    run_cells(pipe, todo, backend=backend, workers=workers, address=address, echo=echo)
    report = write_report(root)
    echo(f"wrote {report}")
    return report
