"""The metadata of a demo file: what every file says about itself, and how it is spelled on disk.

:class:`DemoMetadata` is the self-description stored once per file (in the root attributes): the env id and
its kwargs, the observation and action spaces, the observation layout, the control rate, the names of the
recorded keys, and provenance (demo-rl and package versions, creation time). :class:`ObsField` is one named
slice of the observation vector. Spaces are serialised exactly like Minari does (``{"type": "Box", "dtype",
"shape", "low", "high"}`` as JSON), so an export to Minari copies them verbatim.

:func:`metadata_mismatch` compares two metadata records on the fields that decide whether their episodes can
be mixed (appending to a file, concatenating files); provenance fields are ignored.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from demo_rl import __version__
from demo_rl.config import from_dict, to_dict
from demo_rl.data.perturb import PerturbConfig
from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.layout import ObsField
from demo_rl.runinfo import package_versions, utc_now

SCHEMA_VERSION = 3
"""The newest schema version: this demo-rl reads files up to it. Version 2 adds assisted driving (the root
attribute ``assisted`` and, per episode, ``interventions`` and ``agent_actions``); version 3 adds perturbed
driving (the root attribute ``perturbation`` and, per episode, ``applied_actions`` and ``perturbed``,
:mod:`demo_rl.data.perturb`). A file uses the lowest version that describes it, so a plain file is still
written as version 1 and older demo-rl keeps reading it, and refuses a newer one with a clear error."""

ASSISTED_SCHEMA_VERSION = 2
"""The first schema version with assisted driving."""

PERTURBED_SCHEMA_VERSION = 3
"""The first schema version with perturbed driving (``--perturb``)."""

FORMAT_NAME = "demo_rl.demos"
"""Value of the root attribute ``format`` that marks a demo-rl demonstration file."""


def layout_from_dicts(items: Sequence[Any]) -> tuple[ObsField, ...]:
    """Turn ``{name, start, stop, scale, description}`` dicts into a tuple of :class:`ObsField`.

    Also accepted: :class:`ObsField` instances and any object with those attributes (e.g. the env's own
    ``env.unwrapped.observation_layout`` entries).

    Raises:
        DemoFileError: for an unknown or missing key or a value of the wrong type.
    """
    out = []
    for i, item in enumerate(items):
        if isinstance(item, ObsField):
            out.append(item)
            continue
        if not isinstance(item, Mapping):
            item = {k: getattr(item, k) for k in _FIELD_KEYS if hasattr(item, k)}
        try:
            out.append(from_dict(ObsField, item, where=f"observation layout[{i}]"))
        except ConfigError as exc:
            raise DemoFileError(str(exc)) from None
    return tuple(out)


_FIELD_KEYS = ("name", "start", "stop", "scale", "description")


def space_to_dict(space: gymnasium.spaces.Space[Any]) -> dict[str, Any]:
    """Serialise a Box space the way Minari does: ``{"type": "Box", "dtype", "shape", "low", "high"}``.

    Raises:
        DemoFileError: if ``space`` is not a :class:`gymnasium.spaces.Box`.
    """
    if not isinstance(space, gymnasium.spaces.Box):
        raise DemoFileError(f"only gymnasium Box spaces are supported, got {type(space).__name__}")
    return {
        "type": "Box",
        "dtype": str(space.dtype),
        "shape": list(space.shape),
        "low": space.low.tolist(),
        "high": space.high.tolist(),
    }


def space_from_dict(data: Any, *, where: str) -> gymnasium.spaces.Box:
    """Rebuild a Box space from :func:`space_to_dict` output.

    Raises:
        DemoFileError: if ``data`` is not a serialised Box space.
    """
    if not isinstance(data, Mapping) or data.get("type") != "Box":
        raise DemoFileError(f"{where}: expected a serialised Box space")
    try:
        dtype = np.dtype(data["dtype"])
        shape = tuple(int(n) for n in data["shape"])
        low = np.asarray(data["low"], dtype=dtype)
        high = np.asarray(data["high"], dtype=dtype)
        return gymnasium.spaces.Box(low=low, high=high, shape=shape, dtype=dtype)  # type: ignore[arg-type]
    except (KeyError, TypeError, ValueError) as exc:
        raise DemoFileError(f"{where}: invalid Box space ({exc})") from None


def describe_space(space: gymnasium.spaces.Space[Any]) -> str:
    """Return a one-line description of a space, e.g. ``Box(shape=(22,), dtype=float32, [-inf, inf])``."""
    if isinstance(space, gymnasium.spaces.Box):
        lo, hi = float(np.min(space.low)), float(np.max(space.high))
        return f"Box(shape={space.shape}, dtype={space.dtype}, [{lo:g}, {hi:g}])"
    return repr(space)


def canonical_json(value: Any, *, what: str) -> str:
    """Return ``value`` as sorted-key JSON (numpy arrays and scalars as lists and numbers).

    Raises:
        DemoFileError: naming ``what`` if ``value`` holds something that is not JSON data.
    """
    try:
        return json.dumps(value, sort_keys=True, allow_nan=True, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise DemoFileError(f"{what} is not JSON-serialisable ({exc})") from None


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray | np.generic):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")


@dataclass(frozen=True)
class DemoMetadata:
    """What a demo file says about itself; stored once, in the root attributes of the HDF5 file.

    Attributes:
        env_id: the registered Gymnasium id with its version, e.g. ``"demo_rl/CarMaze-v0"``.
        observation_space: the env's observation space (a Box).
        action_space: the env's action space (a Box; demo-rl's are ``Box(-1, 1, (A,))``).
        observation_layout: named slices of the observation vector; dicts with the :class:`ObsField` keys are
            accepted and converted.
        control_rate_hz: env steps per simulated second (Hz).
        env_config: the kwargs the env was made with (JSON data), so ``gymnasium.make(env_id, **env_config)``
            rebuilds it.
        key_names: names of the keyboard keys whose states are recorded per step, in column order (``K`` =
            ``len(key_names)``); empty when no key states are recorded.
        info_keys: keys of the env's ``info`` dicts to record per step (numeric values only); empty for none.
        description: free text about the recording session or generator.
        assisted: episodes are assisted driving (``demo-rl record --assist``): every step stores who drove
            (``interventions``, 1 = the person) and the agent's proposed action (``agent_actions``).
        perturbation: the perturbation settings (:class:`~demo_rl.data.perturb.PerturbConfig` as a dict) of a
            perturbed file (``--perturb``): every step stores the applied action (``applied_actions``) and
            whether it differs from the label (``perturbed``); ``None`` for a file without perturbation.
        schema_version: the file schema version; 0 (the default) picks the lowest that describes the file: 1,
            :data:`ASSISTED_SCHEMA_VERSION` when ``assisted``, :data:`PERTURBED_SCHEMA_VERSION` when perturbed.
        demo_rl_version: ``demo_rl.__version__`` of the writer that created the file.
        package_versions: versions of Python and the key packages when the file was created.
        created_utc: creation time of the file, UTC ISO 8601.
    """

    env_id: str
    observation_space: gymnasium.spaces.Box
    action_space: gymnasium.spaces.Box
    observation_layout: tuple[ObsField, ...]
    control_rate_hz: float
    env_config: Mapping[str, Any] = field(default_factory=dict)
    key_names: tuple[str, ...] = ()
    info_keys: tuple[str, ...] = ()
    description: str = ""
    assisted: bool = False
    perturbation: Mapping[str, Any] | None = None
    schema_version: int = 0
    demo_rl_version: str = __version__
    package_versions: Mapping[str, str] = field(default_factory=package_versions)
    created_utc: str = field(default_factory=utc_now)

    def __post_init__(self) -> None:
        """Normalise the sequences and check that the fields agree with each other."""
        object.__setattr__(self, "observation_layout", layout_from_dicts(self.observation_layout))
        object.__setattr__(self, "key_names", tuple(self.key_names))
        object.__setattr__(self, "info_keys", tuple(self.info_keys))
        config_text = canonical_json(to_dict(dict(self.env_config)), what="metadata: env_config")
        object.__setattr__(self, "env_config", json.loads(config_text))
        object.__setattr__(self, "package_versions", dict(self.package_versions))
        if self.perturbation is not None:
            if not isinstance(self.perturbation, Mapping):
                raise DemoFileError("metadata: perturbation must be a mapping of PerturbConfig settings")
            settings = PerturbConfig.from_json_dict(self.perturbation, where="metadata: perturbation")
            object.__setattr__(self, "perturbation", settings.to_json_dict())
        if self.schema_version == 0:
            lowest = PERTURBED_SCHEMA_VERSION if self.perturbation is not None else 1
            object.__setattr__(self, "schema_version", max(lowest, ASSISTED_SCHEMA_VERSION if self.assisted else 1))
        if self.assisted and self.schema_version < ASSISTED_SCHEMA_VERSION:
            raise DemoFileError(f"metadata: assisted driving needs schema version {ASSISTED_SCHEMA_VERSION} or newer")
        if self.perturbation is not None and self.schema_version < PERTURBED_SCHEMA_VERSION:
            raise DemoFileError(f"metadata: perturbed driving needs schema version {PERTURBED_SCHEMA_VERSION} or newer")
        if not self.env_id:
            raise DemoFileError("metadata: env_id is empty")
        for name in ("observation_space", "action_space"):
            space_to_dict(getattr(self, name))  # raises for a non-Box space
        if not (math.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise DemoFileError(f"metadata: control_rate_hz must be positive, got {self.control_rate_hz}")
        obs_shape = self.observation_space.shape
        for f in self.observation_layout:
            if len(obs_shape) != 1 or f.stop > obs_shape[0]:
                raise DemoFileError(
                    f"metadata: observation layout field {f.name!r} [{f.start}, {f.stop}) does not fit the "
                    f"observation shape {obs_shape}"
                )
        for what, names in (("key_names", self.key_names), ("info_keys", self.info_keys)):
            if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
                raise DemoFileError(f"metadata: {what} must be distinct non-empty strings, got {list(names)}")

    @classmethod
    def for_env(
        cls,
        env: gymnasium.Env[Any, Any],
        *,
        observation_layout: Sequence[Any] | None = None,
        control_rate_hz: float | None = None,
        env_config: Mapping[str, Any] | None = None,
        key_names: Sequence[str] = (),
        info_keys: Sequence[str] = (),
        description: str = "",
        assisted: bool = False,
        perturbation: Mapping[str, Any] | None = None,
    ) -> DemoMetadata:
        """Build the metadata of an env made with ``gymnasium.make`` (env id and spaces are read from it).

        Args:
            env: the (possibly wrapped) env the demos are recorded in; ``env.spec`` must be set.
            observation_layout: named slices of the observation vector; defaults to
                ``env.unwrapped.observation_layout``.
            control_rate_hz: env steps per simulated second; defaults to ``1 / env.unwrapped.control_dt``.
            env_config: the kwargs the env was made with; defaults to ``env.spec.kwargs``.
            key_names: names of the recorded keys, in column order.
            info_keys: info keys to record per step.
            description: free text.
            assisted: the episodes are assisted driving (interventions and agent actions per step).
            perturbation: the perturbation settings of perturbed driving (applied actions per step), or None.

        Raises:
            DemoFileError: if the env has no spec, its spaces are not Boxes, or a default is unavailable.
        """
        if env.spec is None:
            raise DemoFileError("the env has no spec; make it with gymnasium.make(env_id)")
        unwrapped = env.unwrapped
        if observation_layout is None:
            observation_layout = getattr(unwrapped, "observation_layout", None)
            if observation_layout is None:
                raise DemoFileError(f"{env.spec.id} has no observation_layout; pass observation_layout=")
        if control_rate_hz is None:
            dt = getattr(unwrapped, "control_dt", None)
            if not dt:
                raise DemoFileError(f"{env.spec.id} has no control_dt; pass control_rate_hz=")
            control_rate_hz = 1.0 / float(dt)
        return cls(
            env_id=env.spec.id,
            observation_space=env.observation_space,  # type: ignore[arg-type]
            action_space=env.action_space,  # type: ignore[arg-type]
            observation_layout=layout_from_dicts(observation_layout),
            control_rate_hz=float(control_rate_hz),
            env_config=dict(env.spec.kwargs if env_config is None else env_config),
            key_names=tuple(key_names),
            info_keys=tuple(info_keys),
            description=description,
            assisted=assisted,
            perturbation=perturbation,
        )

    def to_attrs(self) -> dict[str, Any]:
        """Return the root attributes that store this metadata (strings, numbers and JSON text)."""
        extra: dict[str, Any] = {"assisted": True} if self.assisted else {}
        if self.perturbation is not None:
            extra["perturbation"] = canonical_json(self.perturbation, what="metadata: perturbation")
        return extra | {
            "format": FORMAT_NAME,
            "schema_version": self.schema_version,
            "env_id": self.env_id,
            "env_config": canonical_json(self.env_config, what="metadata: env_config"),
            "observation_space": json.dumps(space_to_dict(self.observation_space)),
            "action_space": json.dumps(space_to_dict(self.action_space)),
            "observation_layout": json.dumps(to_dict(list(self.observation_layout))),
            "control_rate_hz": float(self.control_rate_hz),
            "key_names": json.dumps(list(self.key_names)),
            "info_keys": json.dumps(list(self.info_keys)),
            "description": self.description,
            "demo_rl_version": self.demo_rl_version,
            "package_versions": json.dumps(dict(self.package_versions), sort_keys=True),
            "created_utc": self.created_utc,
        }

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any], *, where: str) -> DemoMetadata:
        """Rebuild the metadata from root attributes, checking the format marker and schema version.

        Args:
            attrs: the root attributes (e.g. ``h5py.File.attrs``).
            where: the file name, prefixed to error messages.

        Raises:
            DemoFileError: if the file is not a demo-rl file, has a newer schema or a bad attribute.
        """
        if _text(attrs.get("format")) != FORMAT_NAME:
            raise DemoFileError(f"{where}: not a demo-rl demo file (root attribute 'format' is missing)")
        version = attrs.get("schema_version")
        if version is None:
            raise DemoFileError(f"{where}: missing metadata attribute 'schema_version'")
        if int(version) > SCHEMA_VERSION:
            raise DemoFileError(
                f"{where}: schema version {int(version)} is newer than supported ({SCHEMA_VERSION}); upgrade demo-rl"
            )
        if int(version) < 1:
            raise DemoFileError(f"{where}: invalid schema version {int(version)}")

        def get(name: str) -> Any:
            if name not in attrs:
                raise DemoFileError(f"{where}: missing metadata attribute {name!r}")
            return attrs[name]

        def get_json(name: str) -> Any:
            try:
                return json.loads(_text(get(name)))
            except json.JSONDecodeError:
                raise DemoFileError(f"{where}: metadata attribute {name!r} is not valid JSON") from None

        layout = get_json("observation_layout")
        if not isinstance(layout, list):
            raise DemoFileError(f"{where}: metadata attribute 'observation_layout' is not a list")
        try:
            return cls(
                env_id=_text(get("env_id")),
                observation_space=space_from_dict(get_json("observation_space"), where=f"{where}: observation_space"),
                action_space=space_from_dict(get_json("action_space"), where=f"{where}: action_space"),
                observation_layout=layout_from_dicts(layout),
                control_rate_hz=float(get("control_rate_hz")),
                env_config=get_json("env_config"),
                key_names=tuple(get_json("key_names")),
                info_keys=tuple(get_json("info_keys")),
                description=_text(attrs.get("description", "")),
                assisted=bool(attrs.get("assisted", False)),
                perturbation=get_json("perturbation") if "perturbation" in attrs else None,
                schema_version=int(version),
                demo_rl_version=_text(get("demo_rl_version")),
                package_versions=get_json("package_versions"),
                created_utc=_text(get("created_utc")),
            )
        except DemoFileError as exc:
            msg = str(exc)
            raise DemoFileError(msg if msg.startswith(f"{where}:") else f"{where}: {msg}") from None
        except (TypeError, ValueError) as exc:
            raise DemoFileError(f"{where}: invalid metadata ({exc})") from None


def metadata_mismatch(a: DemoMetadata, b: DemoMetadata) -> str | None:
    """Return a one-line description of the first format difference between ``a`` and ``b``, or ``None``.

    The compared fields decide whether episodes can be mixed: env id, env config, spaces, observation layout,
    control rate, key names and info keys. Provenance (versions, times, description) is ignored.
    """
    if a.env_id != b.env_id:
        return f"env id differs: {a.env_id!r} vs {b.env_id!r}"
    if a.observation_space != b.observation_space:
        return (
            f"observation space differs: {describe_space(a.observation_space)} vs {describe_space(b.observation_space)}"
        )
    if a.action_space != b.action_space:
        return f"action space differs: {describe_space(a.action_space)} vs {describe_space(b.action_space)}"
    layout = layout_mismatch(a.observation_layout, b.observation_layout)
    if layout is not None:
        return layout
    if not math.isclose(a.control_rate_hz, b.control_rate_hz):
        return f"control rate differs: {a.control_rate_hz:g} Hz vs {b.control_rate_hz:g} Hz"
    if a.key_names != b.key_names:
        return f"key names differ: {list(a.key_names)} vs {list(b.key_names)}"
    if a.info_keys != b.info_keys:
        return f"info keys differ: {list(a.info_keys)} vs {list(b.info_keys)}"
    if a.assisted != b.assisted:
        return "one holds assisted driving (record --assist), the other does not"
    ca, cb = (canonical_json(m.env_config, what="env_config") for m in (a, b))
    if ca != cb:
        return f"env config differs: {ca} vs {cb}"
    return None


def layout_mismatch(a: Sequence[ObsField], b: Sequence[ObsField]) -> str | None:
    """Return a one-line description of the first difference between two observation layouts, or ``None``.

    Fields are compared on ``name``, ``start``, ``stop`` and ``scale``; descriptions are documentation only.
    """
    if len(a) != len(b):
        return f"observation layout differs: {len(a)} fields vs {len(b)} fields"
    for i, (fa, fb) in enumerate(zip(a, b, strict=True)):
        for attr in _LAYOUT_KEYS:
            va, vb = getattr(fa, attr), getattr(fb, attr)
            if va != vb:
                return f"observation layout differs at field {i} ({fa.name!r}): {attr} {va!r} vs {vb!r}"
    return None


_LAYOUT_KEYS = ("name", "start", "stop", "scale")


def _text(value: Any) -> str:
    """Decode an HDF5 string attribute (``bytes`` or ``str``) to ``str``; ``None`` becomes ``""``."""
    if value is None:
        return ""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return str(value)


__all__ = [
    "ASSISTED_SCHEMA_VERSION",
    "FORMAT_NAME",
    "PERTURBED_SCHEMA_VERSION",
    "SCHEMA_VERSION",
    "DemoMetadata",
    "ObsField",
    "describe_space",
    "layout_from_dicts",
    "layout_mismatch",
    "metadata_mismatch",
    "package_versions",
    "space_from_dict",
    "space_to_dict",
    "utc_now",
]
