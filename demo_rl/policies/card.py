"""The model card: what a model zip says about itself, as plain JSON (``card.json`` inside the zip).

Every policy demo-rl writes (``pretrain``'s ``policy.zip``, ``finetune``'s ``model.zip`` and checkpoints, each
ensemble member) is a Stable-Baselines3 zip with one more entry, ``card.json``::

    {"format": "demo-rl-model", "version": 1,
     "vehicle": "car",
     "observation": {"lidar": true, "standstill_time": true, "standstill_hold": 0.5, "standstill_scale": 8.0},
     "policy": {"net_arch": [512, 512, 512], "activation": "relu", "action_head": "mixture",
                "mixture_components": 3, "log_std_init": 0.0},
     "residual": null,
     "observation_space": {"shape": [23], "low": [...], "high": [...]},
     "action_space": {"shape": [2], "low": [-1, -1], "high": [1, 1]},
     "recipe": {"stage": "finetune", "command": "...", "config": {...}, "git_sha": "...", "steps": 1001472}}

:func:`read_card` is the one reader: :mod:`demo_rl.policies.loader` builds the policy from the card and loads its
weights with ``torch.load(weights_only=True)``, so loading a model never unpickles anything (the SB3 ``data``
entry, which holds cloudpickled objects, is never read). :func:`check_card_fits` is the one check every
consumer makes (evaluation, ensembles, ``finetune --init``, DAgger's ``--expert``).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from demo_rl.config import from_dict, to_dict
from demo_rl.envs.config import ObservationConfig
from demo_rl.errors import ConfigError, ModelError
from demo_rl.policies.ppo import PPOConfig
from demo_rl.policies.residual import ResidualConfig, describe_residual

CARD_NAME = "card.json"
"""The card's entry name inside a model zip."""
CARD_FORMAT = "demo-rl-model"
"""The card's ``format`` field."""
CARD_VERSION = 1
"""The card's ``version`` field; readers refuse other versions."""
ARCHITECTURE_FIELDS = ("net_arch", "activation", "action_head", "mixture_components", "log_std_init")
"""The :class:`~demo_rl.policies.ppo.PPOConfig` fields that shape the policy network (the card's ``policy``)."""


@dataclass(frozen=True)
class BoxSpec:
    """A ``gymnasium.spaces.Box`` as plain numbers (float32)."""

    shape: tuple[int, ...]
    """The box's shape."""
    low: tuple[float, ...]
    """Lower bounds, flattened."""
    high: tuple[float, ...]
    """Upper bounds, flattened."""

    @classmethod
    def of(cls, space: Any) -> BoxSpec:
        """The spec of a ``Box`` space."""
        return cls(
            shape=tuple(int(n) for n in space.shape),
            low=tuple(float(v) for v in space.low.reshape(-1)),
            high=tuple(float(v) for v in space.high.reshape(-1)),
        )

    def to_space(self) -> Any:
        """The ``gymnasium.spaces.Box``."""
        import gymnasium as gym
        import numpy as np

        low = np.array(self.low, dtype=np.float32).reshape(self.shape)
        high = np.array(self.high, dtype=np.float32).reshape(self.shape)
        return gym.spaces.Box(low=low, high=high, dtype=np.float32)

    def same_as(self, space: Any) -> bool:
        """Whether ``space`` has this shape and these bounds (to float32 precision)."""
        import numpy as np

        if tuple(getattr(space, "shape", ()) or ()) != self.shape:
            return False
        return bool(
            np.allclose(np.asarray(space.low).reshape(-1), self.low)
            and np.allclose(np.asarray(space.high).reshape(-1), self.high)
        )


@dataclass(frozen=True)
class ModelCard:
    """What a model zip says about itself (module docstring)."""

    vehicle: str
    """``car`` or ``drone``."""
    observation: ObservationConfig
    """What the policy observes."""
    policy: PPOConfig
    """The architecture (:data:`ARCHITECTURE_FIELDS`; the other PPO fields keep their defaults)."""
    observation_space: BoxSpec
    """The policy's observation space (the env's, plus the base action for a residual policy)."""
    action_space: BoxSpec
    """The policy's action space."""
    residual: ResidualConfig = field(default_factory=ResidualConfig)
    """The base controller a residual policy corrects (``base: none`` for an ordinary policy)."""
    recipe: dict[str, Any] = field(default_factory=dict)
    """How the model was made: the stage, the command, the resolved config, the git SHA, the steps (free-form,
    for people; no loader reads it)."""

    def __post_init__(self) -> None:
        if self.vehicle not in ("car", "drone"):
            raise ConfigError(f"model card: vehicle must be 'car' or 'drone', got {self.vehicle!r}")

    @classmethod
    def for_model(
        cls,
        model: Any,
        vehicle: str,
        observation: ObservationConfig,
        ppo: PPOConfig,
        residual: ResidualConfig | None = None,
        recipe: dict[str, Any] | None = None,
    ) -> ModelCard:
        """The card of an SB3 ``model`` (or policy) trained with these settings."""
        arch = PPOConfig(**{name: getattr(ppo, name) for name in ARCHITECTURE_FIELDS})
        return cls(
            vehicle=vehicle,
            observation=observation,
            policy=arch,
            observation_space=BoxSpec.of(model.observation_space),
            action_space=BoxSpec.of(model.action_space),
            residual=residual or ResidualConfig(),
            recipe=dict(recipe or {}),
        )

    def to_json(self) -> dict[str, Any]:
        """The card as JSON-ready values."""
        policy = to_dict(self.policy)
        return {
            "format": CARD_FORMAT,
            "version": CARD_VERSION,
            "vehicle": self.vehicle,
            "observation": to_dict(self.observation),
            "policy": {name: policy[name] for name in ARCHITECTURE_FIELDS},
            "residual": to_dict(self.residual) if self.residual.enabled else None,
            "observation_space": to_dict(self.observation_space),
            "action_space": to_dict(self.action_space),
            "recipe": to_dict(self.recipe),
        }

    @classmethod
    def from_json(cls, raw: Any, where: str) -> ModelCard:
        """Parse a card; anything missing, unknown or malformed is a :class:`ModelError` naming ``where``."""
        if not isinstance(raw, dict) or raw.get("format") != CARD_FORMAT:
            raise ModelError(f"{where}: {CARD_NAME} is not a demo-rl model card")
        if raw.get("version") != CARD_VERSION:
            raise ModelError(f"{where}: model card version {raw.get('version')!r}; this demo-rl reads {CARD_VERSION}")
        body = {k: v for k, v in raw.items() if k not in ("format", "version")}
        if body.get("residual") is None:
            body.pop("residual", None)
        try:
            return from_dict(cls, body, where=f"{where}: {CARD_NAME}")
        except ConfigError as exc:
            raise ModelError(str(exc)) from None

    def describe(self) -> str:
        """``a car policy (lidar, standstill clock (hold 0.5 s, scale 8 s))``: for messages."""
        kind = describe_residual(self.residual if self.residual.enabled else None)
        return f"a {self.vehicle} model ({self.observation.describe()}; {kind})"


def card_text(card: ModelCard) -> str:
    """The ``card.json`` entry of a model zip."""
    return json.dumps(card.to_json(), indent=2) + "\n"


def write_card(path: str | Path, card: ModelCard) -> None:
    """Add (or replace) ``card.json`` in the zip at ``path``."""
    p = Path(path)
    text = card_text(card)
    with zipfile.ZipFile(p) as zf:
        entries = [(info, zf.read(info.filename)) for info in zf.infolist() if info.filename != CARD_NAME]
    tmp = p.with_name(p.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as out:
        for info, blob in entries:
            out.writestr(info, blob)
        out.writestr(CARD_NAME, text)
    tmp.replace(p)


def read_card(zf: zipfile.ZipFile, where: str) -> ModelCard:
    """The card of an open model zip.

    Raises:
        ModelError: no card (a zip not written by this demo-rl), or a card that cannot be read.
    """
    try:
        blob = zf.read(CARD_NAME)
    except KeyError:
        raise ModelError(
            f"{where}: no {CARD_NAME} model card in the zip (not a demo-rl model, or one from an older demo-rl); "
            "demo-rl loads only carded models, so that loading never runs code from the file"
        ) from None
    try:
        raw = json.loads(blob)
    except ValueError as exc:
        raise ModelError(f"{where}: {CARD_NAME} is not valid JSON ({exc})") from None
    return ModelCard.from_json(raw, where)


def check_card_fits(
    card: ModelCard,
    where: str,
    *,
    vehicle: str,
    observation: ObservationConfig | None = None,
    residual: ResidualConfig | None = None,
    action_head: str | None = None,
) -> None:
    """Raise a one-line :class:`ModelError` unless the model of ``card`` fits what the caller needs.

    Args:
        card: the model's card.
        where: the model's file, for the message.
        vehicle: the vehicle it must drive.
        observation: the observation it must take (None: any).
        residual: the residual setting it must have (None: any).
        action_head: the action head it must have (None: any).
    """
    if card.vehicle != vehicle:
        raise ModelError(f"{where}: a {card.vehicle} model cannot drive the {vehicle}")
    if observation is not None and card.observation != observation:
        raise ModelError(
            f"{where}: the model observes {card.observation.describe()}, this run gives {observation.describe()} "
            "(set observation to match the model's card)"
        )
    if residual is not None and card.residual != residual:
        mine = describe_residual(residual if residual.enabled else None)
        raise ModelError(
            f"{where}: the model is {describe_residual(card.residual if card.residual.enabled else None)}, "
            f"this run trains {mine} (set residual to match)"
        )
    if action_head is not None and card.policy.action_head != action_head:
        raise ModelError(
            f"{where}: the model has a {card.policy.action_head} action head, this run a {action_head} one "
            "(set ppo.action_head to match)"
        )
