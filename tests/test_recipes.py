"""Every committed recipe and pipeline file loads with today's configs (unknown keys are errors)."""

from __future__ import annotations

from pathlib import Path

import pytest

from demo_rl.ablate.spec import load_pipeline
from demo_rl.config import from_dict, load_yaml
from demo_rl.finetune.config import FinetuneConfig
from demo_rl.finetune.curriculum import Curriculum
from demo_rl.pretrain.config import PretrainConfig

ROOT = Path(__file__).resolve().parents[1] / "pipelines"
RECIPES = sorted((ROOT / "recipes").rglob("*.yaml"))


@pytest.mark.parametrize("path", RECIPES, ids=[p.relative_to(ROOT).as_posix() for p in RECIPES])
def test_recipe_loads(path: Path) -> None:
    if "curriculum" in path.name:
        assert Curriculum.from_yaml(path).lessons
        return
    if path.parent.name == "recipes":  # a whole recipe for demo-rl train
        from demo_rl.ablate.recipe import load_recipe

        assert load_recipe(path).steps > 0
        return
    raw = load_yaml(path)
    cls = PretrainConfig if "method" in raw or "dagger" in raw else FinetuneConfig
    assert from_dict(cls, raw, where=str(path))  # type: ignore[type-var]


@pytest.mark.parametrize("path", sorted((ROOT / "ablations").glob("*.yaml")), ids=lambda p: p.name)
def test_pipeline_loads(path: Path) -> None:
    assert load_pipeline(path).seeds
