"""One ablation cell (arm × seed): pretrain → finetune → evaluate, resumable, in its own folder.

``RUNS/<arm>/seed_<s>/`` holds ``pretrain/`` (if the arm pretrains), ``finetune/`` (a finetune run folder,
with ``progress.csv`` and ``eval.csv``), ``eval.json`` and finally ``cell.json``, written last: a cell whose
``cell.json`` exists is complete and skipped; an interrupted one resumes (pretraining is redone if it had not
finished, fine-tuning continues from its last checkpoint).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.ablate.spec import Arm, Pipeline, resolve_configs
from demo_rl.agents.spec import EvaluationSpec
from demo_rl.envs.config import ObservationConfig
from demo_rl.runinfo import write_json


@dataclasses.dataclass(frozen=True)
class Cell:
    """An (arm, seed) pair and where it lives."""

    arm: Arm
    seed: int
    dir: Path

    @property
    def key(self) -> str:
        return f"{self.arm.name}/seed_{self.seed}"

    def done(self) -> bool:
        return (self.dir / "cell.json").exists()


def cells(pipe: Pipeline, arms: list[Arm], runs_dir: str | Path) -> list[Cell]:
    """Every (arm, seed) cell, arms in order, seeds in order (an arm's own ``seeds`` if it lists them)."""
    root = Path(runs_dir)
    return [
        Cell(a, s, root / a.name / f"seed_{s}") for a in arms for s in pipe.seeds if a.seeds is None or s in a.seeds
    ]


def evaluate_model(
    model: Any,
    vehicle: str,
    maps: tuple[str, ...],
    random_maps: int,
    difficulty: float,
    seed: int,
    observation: ObservationConfig | None = None,
    time_limit_s: float = 150.0,
) -> dict[str, Any]:
    """Deterministic episodes of a loaded ``model`` on named maps and on held-out random maps (envs built with
    ``observation``), all in one batch (one forward pass per step)."""
    from demo_rl.agents import model_agent
    from demo_rl.agents.batched import batched

    agent = batched(model_agent(model))
    return _evaluate(agent, vehicle, maps, random_maps, difficulty, seed, observation, time_limit_s)


def evaluate_agent(
    make_agent: Callable[[Any], Any],
    vehicle: str,
    maps: tuple[str, ...],
    random_maps: int,
    difficulty: float,
    seed: int,
    observation: ObservationConfig | None = None,
    time_limit_s: float = 150.0,
) -> dict[str, Any]:
    """Deterministic episodes of the agent ``make_agent(env)`` builds for each env (one per episode), on named
    maps and on held-out random maps: the same episodes :func:`evaluate_model` runs, for any agent (a scripted
    driver too)."""
    from demo_rl.agents.batched import PerEnvAgents

    agent = PerEnvAgents(make_agent)
    return _evaluate(agent, vehicle, maps, random_maps, difficulty, seed, observation, time_limit_s)


def held_out_spec(
    maps: tuple[str, ...], random_maps: int, difficulty: float, seed: int, time_limit_s: float
) -> EvaluationSpec:
    """The ablation's evaluation: named map episodes reset with ``seed``, random map ``k`` drawn by the env at
    its reset with ``seed + k`` (the committed held-out protocol)."""
    return EvaluationSpec(
        maps=maps,
        random_maps=random_maps,
        difficulty=difficulty,
        seed=seed,
        random_draw="reset-seed",
        time_limit_s=time_limit_s,
    )


def _evaluate(
    agent: Any,
    vehicle: str,
    maps: tuple[str, ...],
    random_maps: int,
    difficulty: float,
    seed: int,
    observation: ObservationConfig | None,
    time_limit_s: float,
) -> dict[str, Any]:
    from demo_rl.agents.evaluator import run_spec
    from demo_rl.planning.lower_bound import lower_bound_s

    if not maps and not random_maps:
        return {"maps": [], "random": [], "random_success_rate": float("nan")}
    spec = held_out_spec(maps, random_maps, difficulty, seed, time_limit_s)
    rows: list[dict[str, Any]] = []
    for ep in run_spec(spec, vehicle, agent, observation=observation or ObservationConfig()):
        info = ep.rollout.info
        lb = lower_bound_s(ep.maze_map, vehicle)
        t = float(info["time_s"]) if info["success"] else time_limit_s
        rows.append(
            {
                "map": ep.maze_map.name,
                "seed": ep.task.reset_seed,
                "success": bool(info["success"]),
                "time_s": t,
                "collisions": int(info["collisions"]),
                "lower_bound_s": lb,
                "score": lb / t,
            }
        )
        ep.close()
    named, rand = rows[: len(maps)], rows[len(maps) :]
    return {
        "maps": named,
        "random": rand,
        "random_success_rate": float(np.mean([r["success"] for r in rand])) if rand else float("nan"),
    }


def _evaluate_file(pipe: Pipeline, path: Path, observation: ObservationConfig) -> dict[str, Any]:
    """The pipeline's evaluation of the model zip at ``path``."""
    from demo_rl.policies.loader import load_policy

    ev = pipe.evaluation
    return evaluate_model(
        load_policy(path),
        pipe.vehicle,
        ev.maps,
        ev.random_maps,
        ev.difficulty,
        ev.seed,
        observation=observation,
        time_limit_s=ev.time_limit_s,
    )


def run_cell(pipe: Pipeline, cell: Cell, *, echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run (or finish) one cell and return its summary (also written to ``cell.json``)."""
    import torch as th

    from demo_rl.config import project_file
    from demo_rl.finetune.curriculum import Curriculum
    from demo_rl.finetune.train import finetune
    from demo_rl.pretrain.run import pretrain

    if cell.done():
        import json

        return dict(json.loads((cell.dir / "cell.json").read_text()))
    th.set_num_threads(1)
    t0 = time.perf_counter()
    cell.dir.mkdir(parents=True, exist_ok=True)
    pre_cfg, ft_cfg = resolve_configs(pipe, cell.arm, cell.seed)
    ev = pipe.evaluation
    ft_cfg = dataclasses.replace(
        ft_cfg,
        eval_every=ev.curve_every,
        eval_episodes=ev.curve_episodes,
        eval_difficulty=ev.difficulty,
        eval_seed=ev.seed,
        eval_time_limit_s=ev.time_limit_s,
    )
    init = None
    if pre_cfg is not None:
        pre_dir = cell.dir / "pretrain"
        if not (pre_dir / "policy.zip").exists():
            import shutil

            shutil.rmtree(pre_dir, ignore_errors=True)
            pretrain(
                pre_cfg,
                [project_file(d) for d in pipe.demos],
                pre_dir,
                progress_bar=False,
                echo=echo,
                max_episodes=cell.arm.demo_episodes,
            )
        init = pre_dir / "policy.zip"
        if ev.evaluate_start and not (cell.dir / "start_eval.json").exists():
            write_json(cell.dir / "start_eval.json", _evaluate_file(pipe, init, ft_cfg.observation))
    if cell.arm.curriculum is None:
        cur = Curriculum.single(cell.arm.difficulty)
    else:
        path = pipe.curriculum if cell.arm.curriculum == "default" else cell.arm.curriculum
        cur = Curriculum.from_yaml(project_file(path))
    ft_dir = cell.dir / "finetune"
    if not (ft_dir / "model.zip").exists():
        resume = (ft_dir / "checkpoints").is_dir() and any((ft_dir / "checkpoints").glob("step_*.json"))
        if not resume and ft_dir.exists():
            import shutil

            shutil.rmtree(ft_dir)
        finetune(ft_cfg, cur, ft_dir, init=init, resume=resume, progress_bar=False, echo=echo)
    result = _evaluate_file(pipe, ft_dir / "model.zip", ft_cfg.observation)
    write_json(cell.dir / "eval.json", result)
    summary = {
        "arm": cell.arm.name,
        "seed": cell.seed,
        "random_success_rate": result["random_success_rate"],
        "maps": {
            r["map"]: {"success": r["success"], "time_s": r["time_s"], "score": r["score"]} for r in result["maps"]
        },
        "wall_s": time.perf_counter() - t0,
        "pretrain": None if pre_cfg is None else pre_cfg.method,
    }
    if (cell.dir / "start_eval.json").exists():
        import json

        start = json.loads((cell.dir / "start_eval.json").read_text())
        summary["start_random_success_rate"] = start["random_success_rate"]
    write_json(cell.dir / "cell.json", summary)
    return summary
