"""The one small base every pretraining method is built on (:class:`PretrainMethod`), and what methods share.

A method is an object with a name, a one-line summary, what it takes (demos, an expert, an ``--init`` policy)
and two steps that :func:`~demo_rl.pretrain.run.pretrain` calls in order:

1. :meth:`PretrainMethod.prepare` reads and checks everything the run needs before any file is written (a
   refused run leaves no folder) and returns a :class:`Prepared`: the resolved config, the method's data, the
   run folder's metadata, and the ``--init`` policy if the method starts from one;
2. :meth:`PretrainMethod.train` trains the SB3 PPO model that pretraining builds (:func:`make_model`, the
   architecture fine-tuning continues) and returns the sections it adds to ``metrics.json``.

Saving the policy, validating it (beside the ``--init`` policy's) and writing the run folder are the
orchestrator's (:mod:`demo_rl.pretrain.run`), the same for every method. The methods are registered in
:mod:`demo_rl.pretrain.methods`; the CLI's ``--method`` choices, the ablation spec's method names and
``meta.json`` come from there.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from demo_rl.config import to_dict
from demo_rl.errors import ConfigError
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.runinfo import file_sha256


@dataclasses.dataclass(frozen=True)
class RunContext:
    """What :meth:`PretrainMethod.train` may use besides the model."""

    cfg: PretrainConfig
    """The resolved config (:attr:`Prepared.cfg`)."""
    run_dir: Path
    """The run folder (it exists; a method writes its own extra files here)."""
    rng: np.random.Generator
    """The run's generator (seeded from ``cfg.seed``; the demo split has already drawn from it)."""
    logger: Any
    """imitation's logger (TensorBoard and CSV under ``RUN_DIR/tb``)."""
    echo: Callable[[str], None]
    """Where progress lines go."""
    progress_bar: bool
    """Whether to show progress bars."""


@dataclasses.dataclass(frozen=True)
class InitPolicy:
    """The policy a method starts from (``--init``): validated beside the result on the same maps."""

    spec: str
    """As the user gave it (a model zip or a run folder)."""
    path: Path
    """The model zip."""
    loaded: Any
    """The :class:`~demo_rl.policies.loader.LoadedPolicy` (card and weights, never unpickled)."""


@dataclasses.dataclass(frozen=True)
class Prepared:
    """What :meth:`PretrainMethod.prepare` found: everything :meth:`PretrainMethod.train` needs."""

    cfg: PretrainConfig
    """The config the run uses (a method may fill it in, e.g. HG-DAgger takes its ``--init``'s architecture)."""
    data: Any
    """The method's own data (demo trajectories, corrections, a loaded expert, ...)."""
    meta: dict[str, Any]
    """Extra ``meta.json`` entries (demo files and their hashes, the expert, ...)."""
    init: InitPolicy | None = None
    """The ``--init`` policy, if the method starts from one."""
    settings: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Values the method decided while preparing, for its :meth:`~PretrainMethod.train` (not written)."""


@dataclasses.dataclass(frozen=True)
class DemoData:
    """Demo episodes as imitation trajectories, split into training and validation episodes."""

    trajs: list[Any]
    """Every episode used (``max_episodes`` applied), observed as the policy observes."""
    train_idx: list[int]
    """Indices of the training episodes."""
    val_idx: list[int]
    """Indices of the validation episodes (BC's early stopping)."""

    @property
    def train(self) -> list[Any]:
        """The training episodes."""
        return [self.trajs[i] for i in self.train_idx]

    @property
    def validation(self) -> list[Any]:
        """The validation episodes."""
        return [self.trajs[i] for i in self.val_idx]

    @property
    def n_train(self) -> int:
        """Transitions in the training episodes."""
        return sum(len(self.trajs[i].acts) for i in self.train_idx)


class PretrainMethod:
    """The base of the pretraining methods (register a subclass's instance in :mod:`demo_rl.pretrain.methods`).

    The default :meth:`prepare` reads the demo files into a :class:`DemoData`; :meth:`train` must be given.
    """

    name: ClassVar[str]
    """The ``--method`` name (and the ``method`` of a config file, an ablation arm and ``meta.json``)."""
    summary: ClassVar[str]
    """One line for ``--help`` and ``meta.json``."""
    needs_demos: ClassVar[bool] = True
    """Whether the method refuses to run without demo files (DAgger's expert drives instead)."""
    rolls_out: ClassVar[bool] = False
    """Whether PPO itself rolls out (GAIL's generator): the run's venv then has ``ppo.n_envs`` envs, and SB3's
    mini-batch warning is kept (methods that never fill PPO's rollout buffer silence it)."""
    options: ClassVar[frozenset[str]] = frozenset()
    """The method-specific options it takes: ``expert`` (``--expert``), ``init`` (``--init``),
    ``original_demos`` (``--original-demos``)."""
    section: ClassVar[str | None] = None
    """The config section that ``--expert`` and ``--init`` fill in (``dagger``, ``hg_dagger``)."""

    def prepare(
        self,
        cfg: PretrainConfig,
        demo_paths: Sequence[str | Path],
        rng: np.random.Generator,
        *,
        echo: Callable[[str], None],
        max_episodes: int | None = None,
        original_demos: Sequence[str | Path] = (),
    ) -> Prepared:
        """Read and check what the run needs (nothing is written yet); by default the demo files (refused if
        there are none and :attr:`needs_demos`)."""
        if not demo_paths and self.needs_demos:
            raise ConfigError(f"--method {self.name} needs demo files (--demos)")
        demos = load_demo_data(cfg, demo_paths, rng, echo=echo, max_episodes=max_episodes, method=self.name)
        return self.complete(Prepared(cfg=cfg, data=demos, meta=demo_meta(demo_paths, demos)), echo)

    def complete(self, prep: Prepared, echo: Callable[[str], None]) -> Prepared:
        """Add what this method needs beyond the demos (fitted settings, a loaded expert, checks); by default
        nothing. Called by :meth:`prepare` after the demos are read."""
        return prep

    def train(self, model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
        """Train ``model`` (in place); returns the sections this method adds to ``metrics.json``."""
        raise NotImplementedError(f"{type(self).__name__} must define train()")


def demo_meta(demo_paths: Sequence[str | Path], demos: DemoData) -> dict[str, Any]:
    """``meta.json``'s demo files (path and sha256) and episode split."""
    return {
        "demo_files": [{"path": str(p), "sha256": file_sha256(p)} for p in demo_paths],
        "episodes": {"train": demos.train_idx, "validation": demos.val_idx, "used": len(demos.trajs)},
    }


def load_demo_data(
    cfg: PretrainConfig,
    demo_paths: Sequence[str | Path],
    rng: np.random.Generator,
    *,
    echo: Callable[[str], None],
    max_episodes: int | None,
    method: str,
) -> DemoData:
    """The demo files' episodes as the policy observes them, split by ``cfg.bc.validation_fraction``.

    ``max_episodes`` keeps only the first N episodes of the (concatenated) files, for data-size ablations.
    Unfinished demo episodes are imitated as well, with a warning that counts them.
    """
    from demo_rl.pretrain.dataset import load_checked, split_episodes, with_clock, without_lidar

    trajs: list[Any] = []
    if demo_paths:
        demos = load_checked(demo_paths, cfg.vehicle)
        trajs = demos.to_trajectories()
        if max_episodes is not None:
            if max_episodes < 1:
                raise ConfigError(f"max_episodes must be at least 1, got {max_episodes}")
            trajs = trajs[:max_episodes]
        used = demos.episodes[: len(trajs)]
        failed = sum(not ep.success for ep in used)
        if failed:
            echo(
                f"warning: {failed} of {len(used)} demo episodes did not reach the goal (success false); "
                f"{method} imitates them as well (drop them from the demo files to train on finished ones)"
            )
        layout = demos.metadata.observation_layout
        if not cfg.observation.lidar:
            trajs = [without_lidar(t, layout) for t in trajs]
        trajs = [with_clock(t, layout, cfg.observation) for t in trajs]
    train_idx, val_idx = split_episodes(len(trajs), cfg.bc.validation_fraction, rng)
    return DemoData(trajs=trajs, train_idx=train_idx, val_idx=val_idx)


def load_init(spec: str, vehicle: str) -> InitPolicy:
    """The ``--init`` policy: its model zip read from the card and weights, checked to be for ``vehicle``.

    Raises:
        ModelError: a model that cannot be read or is for another vehicle.
    """
    from demo_rl.policies.card import check_card_fits
    from demo_rl.policies.loader import load_policy, policy_file

    path = policy_file(spec)
    loaded = load_policy(path, str(path))
    check_card_fits(loaded.card, str(path), vehicle=vehicle)
    return InitPolicy(spec=spec, path=path, loaded=loaded)


def make_model(cfg: PretrainConfig, venv: Any, rolls_out: bool) -> Any:
    """The SB3 PPO model (the architecture fine-tuning continues) whose policy pretraining trains.

    A method that never fills PPO's rollout buffer (``rolls_out`` false: BC, DAgger) would only be alarmed by
    SB3's warning that the mini-batch size does not divide ``n_steps * n_envs`` (true of its one-env venv), so
    the warning is silenced there; GAIL's generator does roll out, and keeps it.
    """
    from demo_rl.policies.ppo import make_ppo

    with warnings.catch_warnings():
        if not rolls_out:
            warnings.filterwarnings("ignore", message="You have specified a mini-batch size", category=UserWarning)
        return make_ppo(cfg.ppo, venv, cfg.seed)


def save_policy(model: Any, cfg: PretrainConfig, path: Path) -> None:
    """Write ``model``'s policy as a model zip with the card of this pretraining run."""
    from demo_rl.policies.card import ModelCard
    from demo_rl.policies.loader import save_model
    from demo_rl.runinfo import git_sha

    recipe = {"stage": "pretrain", "method": cfg.method, "config": to_dict(cfg), "git_sha": git_sha()}
    save_model(model, path, ModelCard.for_model(model, cfg.vehicle, cfg.observation, cfg.ppo, recipe=recipe))


__all__ = [
    "DemoData",
    "InitPolicy",
    "Prepared",
    "PretrainMethod",
    "RunContext",
    "demo_meta",
    "load_demo_data",
    "load_init",
    "make_model",
    "save_policy",
]
