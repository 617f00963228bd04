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

A residual over its frozen start policy (``"residual": {"base": "init", "scale": 0.3}``,
:mod:`demo_rl.policies.frozen_base`) has one more field, ``"base_policy"``: the frozen base actor's architecture,
with the fields of ``policy`` (whose head, the correction's, is then a Gaussian). Other cards have none.
"""

from __future__ import annotations

import functools
import json
import math
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from demo_rl.config import from_dict, to_dict
from demo_rl.envs.config import ObservationConfig
from demo_rl.errors import ConfigError, ModelError
from demo_rl.jsonsafe import loads_bounded
from demo_rl.policies.bounded import MAX_CARD_BYTES, MAX_JSON_DEPTH, read_entry
from demo_rl.policies.ppo import FrozenBase, PPOConfig, frozen_base_of
from demo_rl.policies.residual import ResidualConfig, describe_residual
from demo_rl.vehicles import VEHICLES

CARD_NAME = "card.json"
"""The card's entry name inside a model zip."""
CARD_FORMAT = "demo-rl-model"
"""The card's ``format`` field."""
CARD_VERSION = 1
"""The card's ``version`` field; readers refuse other versions."""
ARCHITECTURE_FIELDS = ("net_arch", "activation", "action_head", "mixture_components", "log_std_init")
"""The :class:`~demo_rl.policies.ppo.PPOConfig` fields that shape the policy network (the card's ``policy``)."""
MAX_LAYERS = 8
"""Most hidden layers a card's ``net_arch`` may list (demo-rl's recipes use 2–3)."""
MAX_WIDTH = 4096
"""Widest hidden layer a card may declare (demo-rl's recipes use up to 512)."""
MAX_COMPONENTS = 32
"""Most mixture components a card may declare (demo-rl's recipes use 2–3)."""
LOG_STD_RANGE = (-20.0, 5.0)
"""The range of a card's ``log_std_init`` (SB3 starts at 0; the weights carry the trained value)."""
MAX_OBSERVATION = 4096
"""Largest observation a card may declare (the envs observe 22–38 numbers)."""
MAX_PARAMETERS = 16_000_000
"""The parameter budget of one model, and of all members of an ensemble together (the shipped car agent has
1.1 million): a card implying more is refused before any network or weights are read."""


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
    base_policy: PPOConfig | None = None
    """The frozen base actor's architecture (:data:`ARCHITECTURE_FIELDS`) of a residual over its start policy
    (``residual.base: init``); None for every other model."""
    recipe: dict[str, Any] = field(default_factory=dict)
    """How the model was made: the stage, the command, the resolved config, the git SHA, the steps (free-form,
    for people; no loader reads it)."""

    def __post_init__(self) -> None:
        if self.vehicle not in VEHICLES:
            raise ConfigError(f"model card: vehicle must be one of {', '.join(VEHICLES)}, got {self.vehicle!r}")
        if (self.residual.base == "init") != (self.base_policy is not None):
            raise ConfigError("model card: base_policy is given exactly for a residual over its start policy")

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
        """The card of an SB3 ``model`` (or policy) trained with these settings (a residual over its start policy:
        ``policy`` is the correction's architecture, with its Gaussian head, and ``base_policy`` the base's, read
        from the network)."""
        frozen = frozen_base_of(model)
        if frozen is not None:
            ppo = replace(ppo, action_head="gaussian")
        arch = PPOConfig(**{name: getattr(ppo, name) for name in ARCHITECTURE_FIELDS})
        return cls(
            vehicle=vehicle,
            observation=observation,
            policy=arch,
            observation_space=BoxSpec.of(model.observation_space),
            action_space=BoxSpec.of(model.action_space),
            residual=residual or ResidualConfig(),
            base_policy=None if frozen is None else frozen.policy,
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
            **({} if self.base_policy is None else {"base_policy": _architecture(self.base_policy)}),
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
        problem = card_problem(raw)
        if problem is not None:
            raise ModelError(f"{where}: {CARD_NAME}: {problem}")
        body = {k: v for k, v in raw.items() if k not in ("format", "version")}
        for name in ("residual", "base_policy"):
            if body.get(name) is None:
                body.pop(name, None)
        try:
            return from_dict(cls, body, where=f"{where}: {CARD_NAME}")
        except ConfigError as exc:
            raise ModelError(str(exc).splitlines()[0][:300]) from None
        except (TypeError, ValueError, OverflowError) as exc:
            raise ModelError(f"{where}: {CARD_NAME}: {type(exc).__name__}: {str(exc)[:160]}") from None

    def frozen_base(self) -> FrozenBase | None:
        """The frozen base of a residual over its start policy (None for every other model)."""
        if self.residual.base != "init" or self.base_policy is None:
            return None
        return FrozenBase(policy=self.base_policy, scale=self.residual.scale)

    def describe(self) -> str:
        """``a car policy (lidar, standstill clock (hold 0.5 s, scale 8 s))``: for messages."""
        kind = describe_residual(self.residual if self.residual.enabled else None)
        return f"a {self.vehicle} model ({self.observation.describe()}; {kind})"


def _architecture(ppo: PPOConfig) -> dict[str, Any]:
    """The :data:`ARCHITECTURE_FIELDS` of ``ppo`` as JSON-ready values."""
    values = to_dict(ppo)
    return {name: values[name] for name in ARCHITECTURE_FIELDS}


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
    """The card of an open model zip, checked (:func:`card_problem`, :func:`check_card_spaces`).

    Raises:
        ModelError: no card (a zip not written by this demo-rl), or a card that cannot be read, is too large or
            too deep, or has a field out of its type or range (one line naming the file and the field).
    """
    try:
        blob = read_entry(zf, CARD_NAME, MAX_CARD_BYTES, where)
    except KeyError:
        raise ModelError(
            f"{where}: no {CARD_NAME} model card in the zip (not a demo-rl model, or one from an older demo-rl); "
            "demo-rl loads only carded models, so that loading never runs code from the file"
        ) from None
    try:
        raw = loads_bounded(blob, max_depth=MAX_JSON_DEPTH, max_bytes=MAX_CARD_BYTES)
    except ValueError as exc:
        raise ModelError(f"{where}: {CARD_NAME} is not valid JSON ({str(exc)[:160]})") from None
    card = ModelCard.from_json(raw, where)
    check_card_spaces(card, where)
    return card


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and not (isinstance(v, float) and math.isnan(v))


def _policy_problem(policy: Any) -> str | None:
    """What is wrong with a card's raw ``policy`` block (None: nothing), as ``field: problem``."""
    if not isinstance(policy, dict):
        return "policy: not a mapping"
    unknown = [k for k in policy if k not in ARCHITECTURE_FIELDS]
    if unknown:
        return f"policy.{str(unknown[0])[:40]}: unknown field (a card's policy has {', '.join(ARCHITECTURE_FIELDS)})"
    arch = policy.get("net_arch", [])
    if not isinstance(arch, list) or len(arch) > MAX_LAYERS:
        return f"policy.net_arch: must be a list of at most {MAX_LAYERS} layer widths"
    for i, width in enumerate(arch):
        if not _is_int(width) or not 1 <= width <= MAX_WIDTH:
            return f"policy.net_arch[{i}]: must be a whole number from 1 to {MAX_WIDTH}, got {_show(width)}"
    if policy.get("activation", "tanh") not in ("tanh", "relu"):
        return f"policy.activation: must be 'tanh' or 'relu', got {_show(policy.get('activation'))}"
    if policy.get("action_head", "gaussian") not in ("gaussian", "mixture"):
        return f"policy.action_head: must be 'gaussian' or 'mixture', got {_show(policy.get('action_head'))}"
    k = policy.get("mixture_components", 2)
    if not _is_int(k) or not 2 <= k <= MAX_COMPONENTS:
        return f"policy.mixture_components: must be a whole number from 2 to {MAX_COMPONENTS}, got {_show(k)}"
    log_std = policy.get("log_std_init", 0.0)
    lo, hi = LOG_STD_RANGE
    if not _is_number(log_std) or not lo <= log_std <= hi:
        return f"policy.log_std_init: must be a number from {lo:g} to {hi:g}, got {_show(log_std)}"
    return None


def _box_problem(name: str, box: Any) -> str | None:
    """What is wrong with a card's raw ``observation_space`` or ``action_space`` (None: nothing)."""
    if not isinstance(box, dict):
        return f"{name}: not a mapping"
    shape, low, high = box.get("shape"), box.get("low"), box.get("high")
    if not isinstance(shape, list) or len(shape) != 1 or not _is_int(shape[0]) or not 1 <= shape[0] <= MAX_OBSERVATION:
        return f"{name}.shape: must be [n] with n from 1 to {MAX_OBSERVATION}, got {_show(shape)}"
    for key, values in (("low", low), ("high", high)):
        if not isinstance(values, list) or len(values) != shape[0] or not all(_is_number(v) for v in values):
            return f"{name}.{key}: must be a list of {shape[0]} numbers"
    assert isinstance(low, list) and isinstance(high, list)
    if any(a > b for a, b in zip(low, high, strict=True)):
        return f"{name}: a lower bound is above its upper bound"
    return None


def _show(value: Any) -> str:
    """A short rendering of a hostile value for a message (a huge int is not printed digit by digit)."""
    if _is_int(value) and abs(value) >= 10**12:
        return f"a {value.bit_length()}-bit number"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def card_problem(raw: dict[str, Any]) -> str | None:
    """What is wrong with the types, signs and ranges of a raw card's fields, as ``field: problem`` (None:
    nothing); checked before anything is built from the card."""
    if raw.get("vehicle") not in VEHICLES:
        return f"vehicle: must be one of {', '.join(VEHICLES)}, got {_show(raw.get('vehicle'))}"
    for name in ("observation", "policy", "observation_space", "action_space"):
        if name not in raw:
            return f"{name}: missing"
    problem = _policy_problem(raw["policy"])
    for name in ("observation_space", "action_space"):
        problem = problem or _box_problem(name, raw[name])
    residual = raw.get("residual")
    if problem is None and residual is not None and not isinstance(residual, dict):
        problem = "residual: must be null or a mapping"
    problem = problem or _base_policy_problem(raw)
    if problem is None and not isinstance(raw["observation"], dict):
        problem = "observation: not a mapping"
    return problem


def _base_policy_problem(raw: dict[str, Any]) -> str | None:
    """What is wrong with a raw card's ``base_policy``: required (and checked as ``policy`` is) exactly for a
    residual over its start policy, whose own head is then a Gaussian."""
    residual = raw.get("residual")
    over_init = isinstance(residual, dict) and residual.get("base") == "init"
    base = raw.get("base_policy")
    if not over_init:
        return None if base is None else "base_policy: only a residual over its start policy (base: init) has one"
    if base is None:
        return "base_policy: missing (a residual over its start policy must describe its frozen base)"
    problem = _policy_problem(base)
    if problem is not None:
        return f"base_{problem}"
    policy = raw["policy"]
    if isinstance(policy, dict) and policy.get("action_head", "gaussian") != "gaussian":
        return "policy.action_head: a residual over its start policy has a gaussian correction head"
    return None


@functools.lru_cache(maxsize=16)
def _env_dims(vehicle: str, observation: ObservationConfig) -> tuple[int, int]:
    """The observation and action sizes of ``vehicle``'s env observing as ``observation`` says."""
    from demo_rl.envs.registration import env_class

    env = env_class(vehicle)(observation=observation)
    try:
        return int(env.observation_space.shape[0]), int(env.action_space.shape[0])  # type: ignore[index]
    finally:
        env.close()


def check_card_spaces(card: ModelCard, where: str) -> None:
    """Raise a one-line :class:`ModelError` unless the card's spaces are the sizes its vehicle's env gives (with
    its observation, plus the base action for a residual policy)."""
    n_obs, n_act = _env_dims(card.vehicle, card.observation)
    if card.residual.drives:
        n_obs += n_act
    got_obs, got_act = card.observation_space.shape, card.action_space.shape
    if got_act != (n_act,):
        raise ModelError(
            f"{where}: {CARD_NAME}: action_space.shape is {list(got_act)}, the {card.vehicle} acts [{n_act}]"
        )
    if got_obs != (n_obs,):
        raise ModelError(
            f"{where}: {CARD_NAME}: observation_space.shape is {list(got_obs)}, the {card.vehicle} env with this "
            f"card's observation (and residual setting) gives [{n_obs}]"
        )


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
