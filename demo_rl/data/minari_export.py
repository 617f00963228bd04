"""Export demo files as a Minari 0.5 dataset (``demo-rl demos export FILE --format minari --out DIR``).

A Minari dataset ``ID`` lives in ``$MINARI_DATASETS_PATH/ID/data/`` and consists of two files:

* ``metadata.json``: ``dataset_id``, ``total_episodes``, ``total_steps``, ``data_format`` (``"hdf5"``),
  ``observation_space`` / ``action_space`` (serialised spaces, JSON strings), ``minari_version`` (one of the
  versions the installed Minari supports) and optionally ``env_spec`` (a Gymnasium ``EnvSpec`` as JSON) and
  free-form keys (``description``, ``requirements``, ...). Minari reads the spaces and counts from here, not
  from the HDF5 file.
* ``main_data.hdf5``: groups ``episode_0 .. episode_{N-1}`` with datasets ``observations`` (T+1 rows),
  ``actions``, ``rewards``, ``terminations``, ``truncations`` and a group ``infos``; episode attributes
  (``id``, ``total_steps``, ``seed``, ...) become Minari's episode metadata.

demo-rl files already use that HDF5 layout (Minari ignores the extra ``key_states`` dataset and attributes),
so the export copies the complete episodes, renumbered ``0..N-1``, and writes ``metadata.json`` next to them,
with the demo-rl metadata under the key ``"demo_rl"``. The result loads with ``minari.load_dataset(ID)`` (with
``MINARI_DATASETS_PATH=DIR``) or ``minari.MinariDataset(DIR/ID/data)``; Minari itself is not needed to export.

The env spec carries the env kwargs the file records. The recorder keeps each episode's map with the episode,
not in those kwargs, so when every episode was recorded on the same map the export adds it (``map=`` the
built-in name or the map's JSON, which the env accepts), and ``recover_environment()`` rebuilds that map. When
the episodes were recorded on different maps no single env can, and ``metadata.json`` says so (``demo_rl.maps``
and the description); each episode keeps its own map in its metadata (``map``). :func:`map_use` tells which.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import gymnasium

from demo_rl.config import to_dict
from demo_rl.data.episode import map_label
from demo_rl.data.h5io import LIBVER, write_episode
from demo_rl.data.reader import DemoFile, load_demos
from demo_rl.data.schema import DemoMetadata, space_to_dict
from demo_rl.errors import ConfigError, DemoFileError

MINARI_VERSION = "0.5.3"
"""The Minari dataset version whose layout the export follows (written as ``minari_version``)."""

DATASET_ID_RE = re.compile(r"^(?:[-_\w][-_\w/]*[-_\w]+/)?[-_\w]+?-v\d+$")
"""Minari's ``(namespace/)name-vN`` dataset id (the version is required)."""


@dataclasses.dataclass(frozen=True)
class MapUse:
    """The maps the episodes of a (possibly concatenated) demo file were recorded on."""

    specs: tuple[str, ...]
    """The distinct maps, in first-seen order: a built-in name or the map's JSON (keys sorted)."""
    labels: tuple[str, ...]
    """Their short names (:func:`~demo_rl.data.episode.map_label`)."""

    @property
    def shared(self) -> str | None:
        """The one map all episodes share, ``None`` if they were recorded on several."""
        return self.specs[0] if len(self.specs) == 1 else None

    def describe(self, episodes: int) -> str:
        """One sentence for the CLI and the dataset's description."""
        if self.shared is not None:
            return (
                f"All {episodes} episode(s) were recorded on map {self.labels[0]}; recover_environment() "
                "rebuilds it (env kwarg map)."
            )
        shown = ", ".join(self.labels[:5]) + (", …" if len(self.labels) > 5 else "")
        return (
            f"The episodes were recorded on {len(self.specs)} different maps ({shown}): recover_environment() "
            "makes an env that draws a random map at every reset; each episode's own map is its episode "
            "metadata 'map' (a built-in name or the map's JSON, accepted as gymnasium.make(env_id, map=...))."
        )


def map_use(demos: DemoFile) -> MapUse:
    """Which maps the episodes of ``demos`` were recorded on (JSON maps compared by content)."""
    specs: dict[str, str] = {}
    for ep in demos.episodes:
        spec = _canonical_map(ep.map_spec)
        specs.setdefault(spec, map_label(spec))
    return MapUse(tuple(specs), tuple(specs.values()))


def _canonical_map(spec: str) -> str:
    text = spec.strip()
    if not text.startswith("{"):
        return text
    try:
        return json.dumps(json.loads(text), sort_keys=True)
    except json.JSONDecodeError:
        return text


def default_dataset_id(meta: DemoMetadata, source: str | Path) -> str:
    """Return ``demo_rl/<EnvName>/<file stem>-v0``, e.g. ``demo_rl/CarMaze/alice-v0`` for ``alice.h5``."""
    env_name = re.sub(r"-v\d+$", "", meta.env_id.rsplit("/", 1)[-1])
    stem = re.sub(r"[^-\w]", "_", Path(source).stem) or "demos"
    stem = re.sub(r"-v\d+$", "", stem)
    env_name = re.sub(r"[^-\w]", "_", env_name)
    return f"demo_rl/{env_name}/{stem}-v0"


def export_minari(demos: DemoFile | str | Path, out_root: str | Path, *, dataset_id: str | None = None) -> Path:
    """Write ``demos`` as the Minari dataset ``out_root/dataset_id`` and return its ``data`` directory.

    Args:
        demos: a loaded (possibly concatenated) demo file, or the path of one.
        out_root: the datasets root (what ``MINARI_DATASETS_PATH`` should point to).
        dataset_id: Minari id ``(namespace/)name-vN``; defaults to :func:`default_dataset_id`.

    Raises:
        DemoFileError: if the demo file is invalid, has no episodes, or the dataset already exists.
        ConfigError: if ``dataset_id`` is not a valid Minari id.
    """
    if not isinstance(demos, DemoFile):
        demos = load_demos(demos)
    if demos.num_episodes == 0:
        raise DemoFileError(f"{demos.paths[0]}: no episodes to export")
    meta = demos.metadata
    dataset_id = dataset_id or default_dataset_id(meta, demos.paths[0])
    if not DATASET_ID_RE.fullmatch(dataset_id):
        raise ConfigError(f"invalid Minari dataset id {dataset_id!r}: expected (namespace/)name-vN")
    root = Path(out_root)
    target = root / dataset_id
    if target.exists():
        raise DemoFileError(f"{target} already exists; choose another --dataset-id or --out")
    staging = target.parent / f".{target.name}.partial-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    data_dir = staging / "data"
    data_dir.mkdir(parents=True)
    try:
        _write_hdf5(data_dir / "main_data.hdf5", demos)
        metadata = _minari_metadata(dataset_id, demos)
        metadata["dataset_size"] = round(sum(p.stat().st_size for p in data_dir.iterdir()) / 1e6, 1)
        (data_dir / "metadata.json").write_text(json.dumps(metadata), encoding="utf-8")
        os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _write_namespace_files(root, dataset_id)
    return target / "data"


def _write_hdf5(path: Path, demos: DemoFile) -> None:
    import h5py

    with h5py.File(path, "w", libver=LIBVER, track_order=True) as f:
        f.attrs.update(demos.metadata.to_attrs())
        for i, ep in enumerate(demos.episodes):
            write_episode(f, i, ep, recorded_utc=ep.recorded_utc)
            f[f"episode_{i}"].attrs.update({"source_file": ep.source, "source_id": ep.index})
        f.attrs["total_episodes"] = demos.num_episodes
        f.attrs["total_steps"] = demos.num_steps


def _minari_metadata(dataset_id: str, demos: DemoFile) -> dict[str, Any]:
    meta = demos.metadata
    maps = map_use(demos)
    description = meta.description or f"{demos.num_episodes} demonstrations in {meta.env_id} exported from demo-rl"
    drivers = sorted({ep.driver for ep in demos.episodes})
    out: dict[str, Any] = {
        "dataset_id": dataset_id,
        "total_episodes": demos.num_episodes,
        "total_steps": demos.num_steps,
        "data_format": "hdf5",
        "observation_space": json.dumps(space_to_dict(meta.observation_space)),
        "action_space": json.dumps(space_to_dict(meta.action_space)),
        "minari_version": MINARI_VERSION,
        "algorithm_name": f"demo-rl demonstrations ({', '.join(drivers)})",
        "description": f"{description} {maps.describe(demos.num_episodes)}",
        "requirements": [f"demo-rl=={meta.demo_rl_version}"],
        "demo_rl": {
            "env_id": meta.env_id,
            "env_config": dict(meta.env_config),
            "observation_layout": to_dict(list(meta.observation_layout)),
            "control_rate_hz": meta.control_rate_hz,
            "key_names": list(meta.key_names),
            "info_keys": list(meta.info_keys),
            "schema_version": meta.schema_version,
            "demo_rl_version": meta.demo_rl_version,
            "package_versions": dict(meta.package_versions),
            "created_utc": meta.created_utc,
            "source_files": [str(p) for p in demos.paths],
            "maps": {
                "shared": maps.shared is not None,
                "count": len(maps.specs),
                "labels": list(maps.labels),
                "note": maps.describe(demos.num_episodes),
            },
        },
    }
    env_spec = _env_spec_json(meta, maps.shared)
    if env_spec is not None:
        out["env_spec"] = env_spec
    return out


def _env_spec_json(meta: DemoMetadata, shared_map: str | None) -> str | None:
    """The EnvSpec as JSON, with the recorded kwargs and the map all episodes share (if they do); ``None`` if
    the env id is not registered here."""
    try:
        spec = gymnasium.spec(meta.env_id)
        kwargs = {**spec.kwargs, **meta.env_config}
        if shared_map is not None:
            kwargs["map"] = shared_map
        spec = dataclasses.replace(spec, kwargs=kwargs)
        return spec.to_json()
    except Exception:  # unregistered id, or a spec gymnasium cannot serialise: Minari works without it
        return None


def _write_namespace_files(root: Path, dataset_id: str) -> None:
    """Create Minari's ``namespace_metadata.json`` for every namespace level of ``dataset_id``."""
    parts = dataset_id.split("/")[:-1]
    for depth in range(1, len(parts) + 1):
        ns_file = root.joinpath(*parts[:depth], "namespace_metadata.json")
        if not ns_file.exists():
            ns_file.write_text(json.dumps({}), encoding="utf-8")


__all__ = ["DATASET_ID_RE", "MINARI_VERSION", "MapUse", "default_dataset_id", "export_minari", "map_use"]
