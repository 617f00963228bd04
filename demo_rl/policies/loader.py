"""The one way demo-rl reads and writes model zips, without unpickling.

A model zip is a Stable-Baselines3 zip (so ``stable_baselines3.PPO.load`` still opens one, for people who trust
it) plus the model card ``card.json`` (:mod:`demo_rl.policies.card`). Loading reads only two entries:

* ``card.json``, plain JSON: the vehicle, the observation, the architecture and the spaces, from which
  :func:`build_policy` constructs the policy network;
* ``policy.pth``, the network's weights, read with ``torch.load(weights_only=True)``, which refuses anything but
  tensors and plain containers.

SB3's ``data`` entry (cloudpickled classes and schedules) is never read, so a model file cannot run code when
it is loaded. Models are written by :func:`save_model`, which adds the card and, unless asked to keep it,
replaces the optimiser's state with a fresh one (its moments are twice the weights' size and only a resumed
run needs them; fine-tuning's checkpoints keep them).
"""

from __future__ import annotations

import contextlib
import contextvars
import io
import math
import re
import warnings
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.errors import ModelError
from demo_rl.policies.bounded import (
    ENSEMBLE_MANIFEST,
    MAX_WEIGHTS_BYTES,
    first_line,
    is_ensemble_zip,
    open_zip,
    read_entry,
)
from demo_rl.policies.card import CARD_NAME, MAX_PARAMETERS, BoxSpec, ModelCard, card_text, read_card
from demo_rl.policies.ppo import FrozenBase, PPOConfig, policy_class, policy_kwargs
from demo_rl.vehicles import VEHICLE_TABLE

_PICKLES_TRUSTED: contextvars.ContextVar[bool] = contextvars.ContextVar("demo_rl_pickles_trusted", default=False)
"""Whether a zip without a model card may be loaded with SB3's ``PPO.load`` (unpickling: ``--trust-model``)."""

WEIGHTS_NAME = "policy.pth"
"""The SB3 zip entry with the policy's ``state_dict``."""
OPTIMIZER_NAME = "policy.optimizer.pth"
"""The SB3 zip entry with the optimiser's ``state_dict``."""


@dataclass
class LoadedPolicy:
    """A policy network read from a model zip, with its card: what evaluation, ensembles and DAgger drive.

    Attributes:
        policy: the SB3 actor-critic (``ActorCriticPolicy`` or the mixture policy), in evaluation mode.
        card: the model card.
        source: where it came from (a file name), for messages.
    """

    policy: Any
    card: ModelCard
    source: str

    @property
    def observation_space(self) -> Any:
        """The policy's observation space."""
        return self.policy.observation_space

    @property
    def action_space(self) -> Any:
        """The policy's action space."""
        return self.policy.action_space

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """SB3's ``predict``: the action for one observation or a batch, clipped to the action space."""
        return self.policy.predict(observation, state, episode_start, deterministic)


def build_policy(ppo: PPOConfig, observation_space: Any, action_space: Any, base: FrozenBase | None = None) -> Any:
    """A fresh SB3 actor-critic of ``ppo``'s architecture for these spaces (what :func:`make_ppo` would build; with
    ``base``, a residual over a frozen start policy of that architecture, its base weights zero until loaded)."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    cls = policy_class(ppo, base)
    if isinstance(cls, str):
        cls = ActorCriticPolicy
    with warnings.catch_warnings():  # torch's warnings would add lines to a one-line error
        warnings.simplefilter("ignore")
        return cls(observation_space, action_space, lambda _: 0.0, **policy_kwargs(ppo, base))


def _base_shapes(card: ModelCard) -> dict[str, tuple[int, ...]]:
    """The frozen base actor's buffers of a residual over its start policy (none for other cards)."""
    base = card.frozen_base()
    if base is None:
        return {}
    n_obs, n_act = card.observation_space.shape[0], card.action_space.shape[0]
    arch = base.policy
    components = arch.mixture_components if arch.action_head == "mixture" else 0
    sizes = [n_obs, *arch.net_arch, components * (n_act + 1) if components else n_act]
    shapes: dict[str, tuple[int, ...]] = {}
    for i in range(len(sizes) - 1):
        shapes[f"mlp_extractor.policy_net.base.weight_{i}"] = (sizes[i + 1], sizes[i])
        shapes[f"mlp_extractor.policy_net.base.bias_{i}"] = (sizes[i + 1],)
    return shapes


def expected_shapes(card: ModelCard) -> dict[str, tuple[int, ...]]:
    """The ``state_dict`` shapes of the policy the card describes (what :func:`build_policy` builds), computed
    without building it, so that a card's implied size is checked before any memory is spent (a residual over its
    start policy: the correction's actor, the critic and the frozen base's buffers)."""
    ppo = card.policy
    n_obs, n_act = card.observation_space.shape[0], card.action_space.shape[0]
    k = ppo.mixture_components
    mixture = ppo.action_head == "mixture"
    over_base = card.frozen_base() is not None
    shapes: dict[str, tuple[int, ...]] = {"log_std": (k, n_act) if mixture else (n_act,)}
    last = n_obs
    for net in ("policy_net.actor" if over_base else "policy_net", "value_net"):
        last = n_obs
        for i, width in enumerate(ppo.net_arch):
            shapes[f"mlp_extractor.{net}.{2 * i}.weight"] = (width, last)
            shapes[f"mlp_extractor.{net}.{2 * i}.bias"] = (width,)
            last = width
    out = k + k * n_act if mixture else n_act
    head = "action_net.linear" if over_base else "action_net"
    shapes |= {f"{head}.weight": (out, last), f"{head}.bias": (out,)}
    shapes |= {"value_net.weight": (1, last), "value_net.bias": (1,)}
    return shapes | _base_shapes(card)


def card_parameters(card: ModelCard) -> int:
    """The number of parameters of the policy the card describes."""
    return sum(math.prod(shape) for shape in expected_shapes(card).values())


def check_budget(card: ModelCard, where: str) -> int:
    """The card's parameter count; a one-line :class:`ModelError` if it is over :data:`MAX_PARAMETERS`."""
    n = card_parameters(card)
    if n > MAX_PARAMETERS:
        base = "" if card.base_policy is None else f" and base_policy.net_arch {list(card.base_policy.net_arch)}"
        raise ModelError(
            f"{where}: {CARD_NAME}: policy.net_arch {list(card.policy.net_arch)}{base} implies {n:,} parameters, over "
            f"the budget of {MAX_PARAMETERS:,}"
        )
    return n


def check_weights(state: dict[str, Any], card: ModelCard, where: str) -> None:
    """Raise a one-line :class:`ModelError` unless ``state`` holds exactly the finite float tensors of the
    card's shapes (:func:`expected_shapes`)."""
    import torch as th

    expected = expected_shapes(card)
    missing = [k for k in expected if k not in state]
    extra = [k for k in state if k not in expected]
    if missing or extra:
        what = f"lacks {missing[0]!r}" if missing else f"has an entry {str(extra[0])[:60]!r} the card does not"
        raise ModelError(f"{where}: {WEIGHTS_NAME} {what} (the weights do not fit the card's architecture)")
    for name, shape in expected.items():
        t = state[name]
        if not isinstance(t, th.Tensor) or not t.is_floating_point():
            raise ModelError(f"{where}: {WEIGHTS_NAME}: {name} is not a float tensor")
        if tuple(t.shape) != shape:
            raise ModelError(
                f"{where}: {WEIGHTS_NAME}: {name} has shape {list(t.shape)}, the card's architecture {list(shape)}"
            )
        if not bool(th.isfinite(t).all()):
            raise ModelError(f"{where}: {WEIGHTS_NAME}: {name} holds NaN or infinite values")


def read_state_dict(zf: zipfile.ZipFile, name: str, where: str, cap: int = MAX_WEIGHTS_BYTES) -> dict[str, Any]:
    """A ``state_dict`` entry of a model zip (at most ``cap`` bytes), read with ``torch.load(weights_only=True)``."""
    import torch as th

    try:
        blob = read_entry(zf, name, cap, where)
    except KeyError:
        raise ModelError(f"{where}: no {name} in the model zip") from None
    try:
        with warnings.catch_warnings():  # a legacy or odd file makes torch warn; the error says it in one line
            warnings.simplefilter("ignore")
            state = th.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError, RuntimeError, EOFError ... for bad or unsafe files
        raise ModelError(f"{where}: cannot read {name} as weights ({_torch_reason(exc)})") from None
    if not isinstance(state, dict):
        raise ModelError(f"{where}: {name} holds no state dict")
    return state


def _torch_reason(exc: BaseException) -> str:
    """The informative line of a ``torch.load`` error: the weights-only unpickler's own reason (what it refused),
    not its advice to unpickle the file."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc))
    m = re.search(r"WeightsUnpickler error:\s*(.+?)(?: was not an allowed global|\n|$)", text, re.S)
    if m is not None and m.group(1).strip():
        return f"it holds what a weights file must not: {m.group(1).strip()[:120]}; demo-rl never unpickles it"
    return f"{type(exc).__name__}: {first_line(exc)}"


@contextlib.contextmanager
def trusted_pickles(enabled: bool = True) -> Iterator[None]:
    """Within the block, a zip without a model card is loaded with SB3's ``PPO.load`` when ``enabled`` (the
    CLI's ``--trust-model``): that unpickles the zip's ``data``, which runs any code stored in it."""
    token = _PICKLES_TRUSTED.set(enabled)
    try:
        yield
    finally:
        _PICKLES_TRUSTED.reset(token)


def trust_pickles() -> None:
    """Trust zips without a card for the rest of the current context (a CLI command's ``--trust-model``)."""
    _PICKLES_TRUSTED.set(True)


def load_policy(source: str | Path | bytes, where: str | None = None) -> LoadedPolicy:
    """Read a model zip (a path, or its bytes) into a :class:`LoadedPolicy`, without unpickling.

    The card is checked (fields, sizes against the vehicle's env, the parameter budget) and the weights against
    the card's shapes before a network is built; every read is bounded (:mod:`demo_rl.policies.bounded`).

    Raises:
        ModelError: not a zip, no or a bad card (unless :func:`trusted_pickles`), weights that are missing,
            unsafe or do not fit the card.
    """
    where = where or str(source if not isinstance(source, bytes) else "model")
    with open_zip(source, where) as zf:
        if CARD_NAME not in zf.namelist():
            if _PICKLES_TRUSTED.get():
                return _load_pickled(source, where)
            try:
                read_card(zf, where)
            except ModelError as exc:
                raise ModelError(f"{exc}; pass --trust-model to load it with pickle, which runs code from it") from None
        card = read_card(zf, where)
        check_budget(card, where)
        state = read_state_dict(zf, WEIGHTS_NAME, where)
    check_weights(state, card, where)
    try:
        spaces = card.observation_space.to_space(), card.action_space.to_space()
        policy = build_policy(card.policy, *spaces, base=card.frozen_base())
        policy.load_state_dict(state)
    except (RuntimeError, KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"{where}: the weights do not fit the card's architecture ({first_line(exc)})") from None
    policy.set_training_mode(False)
    return LoadedPolicy(policy=policy, card=card, source=where)


def _load_pickled(source: str | Path | bytes, where: str) -> LoadedPolicy:
    """SB3's ``PPO.load`` of a zip without a card (only under :func:`trusted_pickles`); its card is derived from
    the model: the spaces, the architecture, and the observation and residual settings that older demo-rl
    versions stored as attributes."""
    from stable_baselines3 import PPO

    from demo_rl.envs.config import ObservationConfig
    from demo_rl.policies.residual import ResidualConfig

    try:
        model = PPO.load(io.BytesIO(source) if isinstance(source, bytes) else source, device="cpu")
    except Exception as exc:  # SB3 raises many kinds (KeyError, ValueError, pickle and torch errors)
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ModelError(
            f"{where}: cannot load the model with PPO.load ({type(exc).__name__}: {first[:160]})"
        ) from None
    tags = dict(getattr(model, "observation_options", None) or {})
    observation = ObservationConfig(**{k: v for k, v in tags.items() if k in ObservationConfig.__dataclass_fields__})
    residual = ResidualConfig(**(getattr(model, "residual_base", None) or {}))
    shape = tuple(model.observation_space.shape or (0,))
    n = int(shape[0]) - (2 if residual.enabled else 0) - int(observation.standstill_time)
    vehicle = {info.lidar_observation_size: name for name, info in VEHICLE_TABLE.items()}.get(n)
    if vehicle is None:
        raise ModelError(f"{where}: observes {model.observation_space.shape}, neither a car nor a drone model")
    kwargs = model.policy_kwargs
    arch = kwargs.get("net_arch", {})
    ppo = PPOConfig(
        net_arch=tuple(arch.get("pi", arch) if isinstance(arch, dict) else arch),
        activation="relu" if "ReLU" in str(kwargs.get("activation_fn", "")) else "tanh",
        action_head="mixture" if "n_components" in kwargs else "gaussian",
        mixture_components=int(kwargs.get("n_components", 2)),
    )
    card = ModelCard(
        vehicle=vehicle,
        observation=observation,
        policy=ppo,
        observation_space=BoxSpec.of(model.observation_space),
        action_space=BoxSpec.of(model.action_space),
        residual=residual,
        recipe={"stage": "unknown (loaded with --trust-model)"},
    )
    model.policy.set_training_mode(False)
    return LoadedPolicy(policy=model.policy, card=card, source=where)


def policy_file(spec: str | Path) -> Path:
    """The policy zip of a run folder (pretraining's ``RUN_DIR/policy.zip`` or fine-tuning's ``model.zip``), or
    ``spec`` itself when it is a file.

    Raises:
        ModelError: a folder with neither zip, or a path that does not exist.
    """
    p = Path(spec)
    if p.is_dir():
        for name in ("policy.zip", "model.zip"):
            if (p / name).exists():
                return p / name
        raise ModelError(f"{p}: no policy.zip or model.zip in this run folder")
    if not p.exists():
        raise ModelError(f"{p}: no such model file or run folder")
    return p


def policy_card(spec: str | Path) -> ModelCard | None:
    """The model card of a model zip or run folder, read without loading the weights (None for an ensemble zip or
    a zip without a card; loading it then says what is wrong with it).

    Raises:
        ModelError: a card that cannot be read or fails its checks.
    """
    path = policy_file(spec)
    if not zipfile.is_zipfile(path) or is_ensemble_zip(path, ENSEMBLE_MANIFEST):
        return None
    with open_zip(path, str(path)) as zf:
        if CARD_NAME not in zf.namelist():
            return None
        card = read_card(zf, str(path))
    check_budget(card, str(path))
    return card


def save_model(model: Any, path: str | Path, card: ModelCard, *, keep_optimizer: bool = False) -> Path:
    """Save the SB3 ``model`` as a model zip at ``path``: SB3's zip plus ``card``; the optimiser's moments only
    with ``keep_optimizer`` (a fresh optimiser's state otherwise, so SB3 can still load the zip).

    The zip is built in memory and written atomically (:func:`demo_rl.runinfo.atomic_output`): a process killed
    while saving, or a full disk, leaves the previous file at ``path`` (or none), never a partial zip."""
    from demo_rl.runinfo import atomic_output

    buf = io.BytesIO()
    model.save(buf)
    with zipfile.ZipFile(buf) as zf:
        entries = [(info, zf.read(info.filename)) for info in zf.infolist() if info.filename != CARD_NAME]
    fresh = None if keep_optimizer else _fresh_optimizer_state(model.policy.optimizer)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(p) as tmp, zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as out:
        for info, blob in entries:
            out.writestr(info, fresh if fresh is not None and info.filename == OPTIMIZER_NAME else blob)
        out.writestr(CARD_NAME, card_text(card))
    return p


def _fresh_optimizer_state(optimizer: Any) -> bytes:
    import torch as th

    fresh = type(optimizer)(_params_of(optimizer), **optimizer.defaults).state_dict()
    buf = io.BytesIO()
    th.save(fresh, buf)
    return buf.getvalue()


def _params_of(optimizer: Any) -> list[Any]:
    return [p for group in optimizer.param_groups for p in group["params"]]


__all__ = [
    "LoadedPolicy",
    "build_policy",
    "card_parameters",
    "check_budget",
    "check_weights",
    "expected_shapes",
    "load_policy",
    "policy_file",
    "read_state_dict",
    "save_model",
    "trust_pickles",
    "trusted_pickles",
]
