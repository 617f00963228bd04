"""Ablation pipeline files (``pipelines/ablations/*.yaml``): arms, shared budget, seeds, evaluation.

Example::

    name: seeding
    vehicle: car
    seeds: [0, 1, 2, 3, 4]          # listed once, shared by every arm
    steps: 300000                   # fine-tuning env steps per cell
    curriculum: pipelines/curricula/car.yaml
    demos: [demos/car_heuristic.h5]
    finetune: {ppo: {n_envs: 16}}   # FinetuneConfig overrides shared by all arms
    pretrain: {bc: {epochs: 20}}    # PretrainConfig overrides shared by all arms
    evaluation: {maps: [A, B, C, D, E], random_maps: 30, difficulty: 1.0, seed: 20000000}
    arms:
      - {name: ppo}
      - {name: bc-ppo, pretrain: {method: bc}}
      - {name: ppo-no-curriculum, curriculum: null, difficulty: 1.0}

Instead of ``arms``, ``factorial: {resolution: 3, factors: [{name, low: ARM_OVERRIDES, high: ARM_OVERRIDES}]}``
generates the arms of a 2^(k−p) design (:mod:`demo_rl.ablate.factorial`); each arm merges the overrides of its
factor levels in factor order. Unknown keys anywhere are an error.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from demo_rl.config import from_dict, load_yaml, to_dict
from demo_rl.errors import ConfigError
from demo_rl.finetune.config import FinetuneConfig
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.pretrain.methods import get_method
from demo_rl.vehicles import DEFAULT_VEHICLE, VEHICLES

DEFAULT_CURRICULUM = "default"
EVAL_SEED_MIN = 10_000_000
"""Evaluation map seeds must be at least this (training seeds are small): evaluation never sees training maps."""


@dataclass(frozen=True)
class Evaluation:
    """How every cell is evaluated (fixed maps and seeds, disjoint from training)."""

    maps: tuple[str, ...] = ("A", "B", "C", "D", "E")
    """Named maps, one deterministic episode each."""
    random_maps: int = 30
    """Held-out random maps at ``difficulty``."""
    difficulty: float = 1.0
    """Difficulty of the held-out random maps."""
    seed: int = 20_000_000
    """First seed of the held-out maps (≥ 10,000,000)."""
    curve_every: int = 50_000
    """Env steps between evaluations during training (learning curves); 0 disables."""
    curve_episodes: int = 10
    """Held-out maps per learning-curve point."""
    evaluate_start: bool = True
    """Also evaluate every pretrained policy (the clone, before fine-tuning) on the same maps, so that the report
    can say whether fine-tuning improved on its start, seed by seed."""
    time_limit_s: float = 150.0
    """Episode limit of evaluation episodes (150 s, the competition's "did not finish"; lower it only for smoke
    tests — a shorter limit changes what "did not finish" means)."""

    def __post_init__(self) -> None:
        if self.seed < EVAL_SEED_MIN:
            raise ConfigError(f"evaluation.seed must be ≥ {EVAL_SEED_MIN} so that evaluation maps are held out")
        for name, low in (("random_maps", 0), ("curve_every", 0), ("curve_episodes", 1)):
            if getattr(self, name) < low:
                raise ConfigError(f"evaluation.{name} must be at least {low}, got {getattr(self, name)}")
        if not self.time_limit_s > 0:
            raise ConfigError(f"evaluation.time_limit_s must be positive, got {self.time_limit_s}")


@dataclass(frozen=True)
class Arm:
    """One arm: optional pretraining, then fine-tuning."""

    name: str
    """Short name (letters, digits, - and _)."""
    pretrain: dict[str, Any] | None = None
    """PretrainConfig overrides including ``method``; ``None``: no pretraining (pure self-training)."""
    finetune: dict[str, Any] = field(default_factory=dict)
    """FinetuneConfig overrides for this arm."""
    curriculum: str | None = DEFAULT_CURRICULUM
    """Curriculum YAML, ``default`` (the pipeline's), or ``None`` for a fixed ``difficulty``."""
    difficulty: float = 1.0
    """Fixed training difficulty when ``curriculum`` is None."""
    demo_episodes: int | None = None
    """Use only the first N demo episodes (None: all)."""
    seeds: tuple[int, ...] | None = None
    """This arm's seeds, a subset of the pipeline's (None: all of them): a fractional design runs the main arms
    at every seed and the others at fewer. Seed s of every arm shares its training maps, so the arms stay paired."""

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z0-9_+-]{1,64}", self.name):
            raise ConfigError(f"arm name {self.name!r} must be 1–64 letters, digits, '-', '_' or '+'")
        if self.seeds is not None and (not self.seeds or len(set(self.seeds)) != len(self.seeds)):
            raise ConfigError(f"arm {self.name}: seeds must be a non-empty list of distinct integers")


@dataclass(frozen=True)
class Factor:
    """A two-level factor of a factorial design."""

    name: str
    low: dict[str, Any] = field(default_factory=dict)
    high: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Factorial:
    """A fractional factorial design over factors."""

    factors: tuple[Factor, ...]
    resolution: int = 3


@dataclass(frozen=True)
class Pipeline:
    """A whole ablation."""

    name: str
    vehicle: str = DEFAULT_VEHICLE
    seeds: tuple[int, ...] = (0, 1, 2)
    steps: int = 300_000
    curriculum: str = "pipelines/curricula/car.yaml"
    demos: tuple[str, ...] = ()
    finetune: dict[str, Any] = field(default_factory=dict)
    pretrain: dict[str, Any] = field(default_factory=dict)
    evaluation: Evaluation = field(default_factory=Evaluation)
    arms: tuple[Arm, ...] = ()
    factorial: Factorial | None = None
    baseline: str | None = None
    """The arm the others are compared with (probability of improvement); default: the first arm without
    pretraining."""

    def __post_init__(self) -> None:
        if self.vehicle not in VEHICLES:
            raise ConfigError(f"vehicle must be {' or '.join(VEHICLES)}, got {self.vehicle!r}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ConfigError("seeds must be a non-empty list of distinct integers")
        if max(self.seeds) >= EVAL_SEED_MIN:
            raise ConfigError(f"training seeds must be < {EVAL_SEED_MIN} (evaluation seeds start there)")
        if bool(self.arms) == (self.factorial is not None):
            raise ConfigError("give either 'arms' or 'factorial'")
        if self.steps < 1:
            raise ConfigError(f"steps must be at least 1, got {self.steps}")
        if min(self.seeds) < 0:
            raise ConfigError(f"seeds must be ≥ 0, got {min(self.seeds)}")
        for arm in self.arms:
            extra = sorted(set(arm.seeds or ()) - set(self.seeds))
            if extra:
                raise ConfigError(f"arm {arm.name}: seeds {extra} are not among the pipeline's {list(self.seeds)}")


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(a)
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_pipeline(path: str | Path) -> Pipeline:
    """Read and validate a pipeline YAML file (every config override is checked too)."""
    p = Path(path)
    raw = load_yaml(p)
    pipe = from_dict(Pipeline, raw, where=str(p))
    for arm in expand_arms(pipe):
        resolve_configs(pipe, arm, seed=pipe.seeds[0])
    return pipe


def expand_arms(pipe: Pipeline) -> list[Arm]:
    """The arms, generated from the factorial design when there is one."""
    if pipe.factorial is None:
        names = [a.name for a in pipe.arms]
        if len(set(names)) != len(names):
            raise ConfigError("arm names must be unique")
        return list(pipe.arms)
    from demo_rl.ablate.factorial import fractional_design

    fac = pipe.factorial
    design = fractional_design([f.name for f in fac.factors], fac.resolution)
    arms = []
    for row in design.matrix:
        merged: dict[str, Any] = {}
        label = []
        for f, sign in zip(fac.factors, row, strict=True):
            merged = _merge(merged, f.high if sign > 0 else f.low)
            label.append(f"{f.name}{'+' if sign > 0 else '-'}")
        merged["name"] = "_".join(label)
        arms.append(from_dict(Arm, merged, where=f"factorial arm {merged['name']}"))
    return arms


def resolve_configs(pipe: Pipeline, arm: Arm, seed: int) -> tuple[PretrainConfig | None, FinetuneConfig]:
    """The pretrain (or None) and finetune configs of one cell, with every override validated."""
    ft_raw = _merge(_merge({"vehicle": pipe.vehicle, "steps": pipe.steps}, pipe.finetune), arm.finetune)
    ft_raw["seed"] = seed
    ft = from_dict(FinetuneConfig, ft_raw, where=f"arm {arm.name}: finetune")
    pre = None
    if arm.pretrain is None and ft.residual.base == "init":
        raise ConfigError(
            f"arm {arm.name}: residual.base: init corrects the pretrained policy, and this arm pretrains none"
        )
    if arm.pretrain is not None:
        pr_raw = _merge(_merge({"vehicle": pipe.vehicle}, pipe.pretrain), arm.pretrain)
        pr_raw["seed"] = seed
        pr_raw.setdefault("ppo", ft_raw.get("ppo", {}))
        pr_raw.setdefault("observation", to_dict(ft.observation))
        pre = from_dict(PretrainConfig, pr_raw, where=f"arm {arm.name}: pretrain")
        try:
            method = get_method(pre.method)
        except ConfigError as exc:
            raise ConfigError(f"arm {arm.name}: pretrain: {exc}") from None
        if not pipe.demos and method.needs_demos:
            raise ConfigError(f"arm {arm.name} pretrains by {pre.method} but the pipeline lists no demos")
    return pre, ft
