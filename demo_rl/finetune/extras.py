"""The optional parts of a fine-tuning run, each switched on by its config block and composed by the trainer.

An :class:`Extra` has one small interface with a no-op default for every hook: what it adds to the training
envs (:meth:`~Extra.env_kwargs`, :meth:`~Extra.wrap`), to the PPO model (:meth:`~Extra.model_kwargs`,
:meth:`~Extra.attach`), its callbacks, its part of a checkpoint (:meth:`~Extra.state`, :meth:`~Extra.restore`)
and the checks it makes before a run starts. :data:`EXTRAS` lists them in the order the trainer applies them;
:func:`extras_for` gives a run's. :func:`~demo_rl.finetune.train.finetune` has no branch on any of them.

=============== ========================================= ====================================================
extra           config                                    what it adds
=============== ========================================= ====================================================
``warmup``      ``warmup.rollouts`` > 0                   value-only updates first (:class:`DemoPPO`)
``regulariser`` ``regulariser.kind`` ``bc`` or ``kl``       the fading BC / KL term (:class:`DemoPPO`), its demos
``gail_reward`` ``gail_reward.strength`` > 0              GAIL's frozen discriminator reward, its normaliser
``residual``    ``residual.base`` set                     a correction of a driver or of the frozen ``--init``
=============== ========================================= ====================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.errors import ConfigError
from demo_rl.finetune.config import FinetuneConfig


@dataclass(frozen=True)
class RunInputs:
    """What a run's extras may need besides the config.

    Attributes:
        init_path: the ``--init`` model zip (None: from scratch).
        demos: (observations, actions) for the BC regulariser.
        start_step: the env step the session starts at (0, or a resumed checkpoint's).
        echo: where messages go.
    """

    init_path: Path | None
    demos: tuple[np.ndarray, np.ndarray] | None
    start_step: int
    echo: Callable[[str], None]


class Extra:
    """One optional part of a run (see the module docstring); every hook does nothing unless overridden."""

    name = ""

    def __init__(self, cfg: FinetuneConfig, inputs: RunInputs) -> None:
        self.run_cfg, self.inputs = cfg, inputs

    def check(self) -> None:
        """Raise :class:`ConfigError` if the run cannot have this extra (before anything is built)."""

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :func:`~demo_rl.finetune.vec.make_env_fns`."""
        return {}

    def wrap(self, envs: Any) -> None:
        """Wrap the built :class:`~demo_rl.finetune.train.TrainingEnvs` (set ``envs.train_env``)."""

    def model_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :class:`~demo_rl.finetune.ppo.DemoPPO`."""
        return {}

    def attach(self, model: Any) -> None:
        """Set up the built model (after the ``--init`` weights are in, before a checkpoint's are)."""

    def needs_reference(self) -> bool:
        """Whether the model keeps a frozen copy of its start policy for this extra."""
        return False

    def callbacks(self) -> list[Any]:
        """SB3 callbacks the run adds."""
        return []

    def state(self) -> dict[str, Any]:
        """This extra's part of a checkpoint (JSON data)."""
        return {}

    def restore(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state` saved."""


class WarmUp(Extra):
    """Critic warm-up: ``warmup.rollouts`` rollouts of value-only updates with the actor frozen."""

    name = "warmup"

    def __init__(self, cfg: FinetuneConfig, inputs: RunInputs) -> None:
        super().__init__(cfg, inputs)
        self.rollouts = int(cfg.warmup.rollouts or 0)

    def model_kwargs(self) -> dict[str, Any]:
        return {"warmup_rollouts": self.rollouts}


class Regulariser(Extra):
    """The BC (the demos' negative log-likelihood) or KL (to the start policy) term, fading with the steps."""

    name = "regulariser"

    def __init__(self, cfg: FinetuneConfig, inputs: RunInputs) -> None:
        super().__init__(cfg, inputs)
        self.cfg, self.inputs = cfg, inputs
        self.reg = cfg.regulariser

    def check(self) -> None:
        # The BC term needs the demos only while its weight is above zero (it fades to 0 at fade_steps).
        faded = 0 < self.reg.fade_steps <= self.inputs.start_step
        if self.reg.kind == "bc" and self.inputs.demos is None and not faded:
            raise ConfigError("regulariser.kind = bc needs demonstrations (--demos)")
        if self.reg.kind == "kl" and self.inputs.init_path is None and not self.cfg.residual.enabled:
            raise ConfigError("regulariser.kind = kl needs a pretrained policy (--init) or a residual base")

    def model_kwargs(self) -> dict[str, Any]:
        demos = self.inputs.demos
        return {
            "reg_strength": self.reg.strength,
            "reg_fade_steps": self.reg.fade_steps,
            "reg_batch_size": self.reg.batch_size,
            "demo_obs": None if demos is None else demos[0],
            "demo_acts": None if demos is None else demos[1],
        }

    def attach(self, model: Any) -> None:
        model.regulariser = self.reg.kind

    def needs_reference(self) -> bool:
        return self.reg.kind == "kl"


class GAILReward(Extra):
    """GAIL's frozen discriminator reward mixed into the environment's, with its running normaliser."""

    name = "gail_reward"

    def __init__(self, cfg: FinetuneConfig, inputs: RunInputs) -> None:
        super().__init__(cfg, inputs)
        self.cfg, self.inputs = cfg.gail_reward, inputs
        self.wrapper: Any = None

    def wrap(self, envs: Any) -> None:
        from demo_rl.finetune.gail_reward import find_reward_net, load_reward_net, wrap_with_gail_reward

        net_path = find_reward_net(self.cfg, self.inputs.init_path)
        net = load_reward_net(net_path, envs.venv.observation_space, envs.venv.action_space)
        self.wrapper = envs.train_env = envs.gail = wrap_with_gail_reward(envs.venv, net, self.cfg.strength)
        self.inputs.echo(f"GAIL reward from {net_path}, strength {self.cfg.strength}")

    def callbacks(self) -> list[Any]:
        from demo_rl.finetune.gail_reward import GAILRewardCallback

        return [GAILRewardCallback(self.wrapper, self.cfg)]

    def state(self) -> dict[str, Any]:
        from demo_rl.finetune.gail_reward import rms_state

        return {"gail_rms": rms_state(self.wrapper)}

    def restore(self, state: dict[str, Any]) -> None:
        from demo_rl.finetune.gail_reward import restore_rms

        restore_rms(self.wrapper, state["gail_rms"])


class Residual(Extra):
    """A correction of a base's action instead of a whole policy (the card says so too): of a driver, whose action
    the wrapped envs add to the observation, or of the frozen ``--init`` policy, which the model itself holds
    (:func:`~demo_rl.finetune.train.build_model` builds it)."""

    name = "residual"

    def __init__(self, cfg: FinetuneConfig, inputs: RunInputs) -> None:
        super().__init__(cfg, inputs)
        self.cfg = cfg.residual

    def check(self) -> None:
        if self.cfg.base == "init" and self.inputs.init_path is None:
            raise ConfigError("residual.base: init corrects the --init policy, and this run has no --init")

    def env_kwargs(self) -> dict[str, Any]:
        return {"residual": self.cfg} if self.cfg.drives else {}


EXTRAS: tuple[tuple[type[Extra], Callable[[FinetuneConfig], bool]], ...] = (
    (WarmUp, lambda c: bool(c.warmup.rollouts)),
    (Regulariser, lambda c: c.regulariser.kind != "none"),
    (GAILReward, lambda c: c.gail_reward.strength > 0),
    (Residual, lambda c: c.residual.enabled),
)
"""Every extra and when a config switches it on, in the order the trainer applies them."""


def extras_for(cfg: FinetuneConfig, inputs: RunInputs) -> list[Extra]:
    """The extras ``cfg`` switches on, each checked."""
    extras = [cls(cfg, inputs) for cls, on in EXTRAS if on(cfg)]
    for e in extras:
        e.check()
    return extras


__all__ = ["EXTRAS", "Extra", "GAILReward", "Regulariser", "Residual", "RunInputs", "WarmUp", "extras_for"]
