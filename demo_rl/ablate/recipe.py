"""Recipes (``pipelines/recipes/*.yaml``): demos → pretraining → fine-tuning → evaluation in one command.

A recipe is one cell of an ablation written down as the way to make an agent: ``demo-rl train RECIPE.yaml --out
RUN`` runs exactly what :func:`demo_rl.ablate.cell.run_cell` runs for an arm and a seed (so an ablation arm with
the same settings measures the recipe over seeds), then puts the model at ``RUN/model.zip``. Example::

    vehicle: car
    seed: 0
    steps: 400000
    curriculum: pipelines/curricula/car.yaml
    demos: [demos/car_human_model.h5]
    pretrain: {method: bc, bc: {epochs: 30, patience: 5}}   # PretrainConfig overrides; null: pure PPO
    finetune: {observation: {standstill_time: true}}        # FinetuneConfig overrides
    evaluation: {maps: [A, B, C, D, E], random_maps: 100, difficulty: 1.0, seed: 20000000}

Unknown keys anywhere are an error; an interrupted run resumes (``run_cell``'s rules).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from demo_rl.ablate.spec import DEFAULT_CURRICULUM, EVAL_SEED_MIN, Arm, Evaluation, Pipeline, resolve_configs
from demo_rl.config import from_dict, load_yaml, to_dict
from demo_rl.errors import ConfigError
from demo_rl.pretrain.methods import method_names
from demo_rl.runinfo import run_metadata, write_json
from demo_rl.vehicles import DEFAULT_VEHICLE, vehicle_info


@dataclass(frozen=True)
class Recipe:
    """How one agent is made, from demos to a model."""

    vehicle: str = DEFAULT_VEHICLE
    """``car`` or ``drone``."""
    seed: int = 0
    """Seed of pretraining and fine-tuning (training maps, network initialisation, sampling)."""
    steps: int = 400_000
    """Fine-tuning env steps."""
    curriculum: str | None = DEFAULT_CURRICULUM
    """Curriculum YAML; ``default``: ``pipelines/curricula/<vehicle>.yaml``; None: a fixed ``difficulty``."""
    difficulty: float = 1.0
    """Training difficulty when ``curriculum`` is None."""
    demos: tuple[str, ...] = ()
    """Demo files pretraining learns from (repository-relative paths are found from any folder)."""
    demo_episodes: int | None = None
    """Use only the first N demo episodes (None: all)."""
    pretrain: dict[str, Any] | None = None
    """PretrainConfig overrides including ``method``; None: no pretraining (PPO from scratch)."""
    finetune: dict[str, Any] = field(default_factory=dict)
    """FinetuneConfig overrides."""
    evaluation: Evaluation = field(default_factory=Evaluation)
    """The final evaluation (and the learning curve during fine-tuning)."""

    def __post_init__(self) -> None:
        if not 0 <= self.seed < EVAL_SEED_MIN:
            raise ConfigError(f"seed must be in [0, {EVAL_SEED_MIN}), got {self.seed}")

    def as_pipeline(self, name: str) -> tuple[Pipeline, Arm]:
        """The one-arm, one-seed ablation this recipe is."""
        method = None if self.pretrain is None else self.pretrain.get("method")
        if self.pretrain is not None and method is None:
            raise ConfigError(f"pretrain needs a method ({', '.join(method_names())}), or pretrain: null for pure PPO")
        curriculum = self.curriculum
        pipe_curriculum = vehicle_info(self.vehicle).curriculum
        if curriculum not in (None, DEFAULT_CURRICULUM):
            pipe_curriculum, curriculum = str(curriculum), DEFAULT_CURRICULUM
        arm = Arm(
            name=name,
            pretrain=None if self.pretrain is None else {"method": method},
            curriculum=curriculum,
            difficulty=self.difficulty,
            demo_episodes=self.demo_episodes,
        )
        pre = {k: v for k, v in (self.pretrain or {}).items() if k != "method"}
        pipe = Pipeline(
            name=name,
            vehicle=self.vehicle,
            seeds=(self.seed,),
            steps=self.steps,
            curriculum=pipe_curriculum,
            demos=self.demos,
            finetune=dict(self.finetune),
            pretrain=pre,
            evaluation=self.evaluation,
            arms=(arm,),
        )
        resolve_configs(pipe, arm, self.seed)
        return pipe, arm


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file (every config override is checked too)."""
    p = Path(path)
    recipe = from_dict(Recipe, load_yaml(p), where=str(p))
    recipe.as_pipeline(_name(p))
    return recipe


def _name(path: Path) -> str:
    stem = "".join(c if c.isalnum() or c in "-_" else "-" for c in path.stem)[:64]
    return stem or "recipe"


def train(
    recipe_path: str | Path,
    out: str | Path,
    *,
    seed: int | None = None,
    echo: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run a recipe into ``out`` (resuming an interrupted run) and return its summary.

    ``out`` then holds ``pretrain/`` (if the recipe pretrains), ``finetune/`` (the fine-tuning run),
    ``start_eval.json`` (the clone's evaluation), ``eval.json``, ``cell.json`` and ``model.zip``.
    """
    import dataclasses

    from demo_rl.ablate.cell import Cell, run_cell

    p = Path(recipe_path)
    recipe = load_recipe(p)
    if seed is not None:
        recipe = dataclasses.replace(recipe, seed=seed)
    pipe, arm = recipe.as_pipeline(_name(p))
    root = Path(out)
    spec = to_dict(recipe)
    marker = root / "recipe.json"
    if marker.exists():
        if json.loads(marker.read_text()).get("recipe") != json.loads(json.dumps(spec)):
            raise ConfigError(f"{root} holds a run of a different recipe (or seed); choose another --out")
    elif root.exists() and any(root.iterdir()):
        raise ConfigError(f"{root} is not empty and holds no recipe run; choose another --out")
    else:
        root.mkdir(parents=True, exist_ok=True)
        write_json(marker, {"recipe": spec, "file": str(p), "meta": run_metadata(recipe_file=str(p))})
    summary = run_cell(pipe, Cell(arm, recipe.seed, root), echo=echo)
    shutil.copyfile(root / "finetune" / "model.zip", root / "model.zip")
    return summary
