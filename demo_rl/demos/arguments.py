"""The arguments of :func:`demo_rl.demos.generate.generate_demos`, checked before anything is driven: the seed
range, the driver and its settings, the output file (and, to append, that it was generated with the same settings)
and the fixed map, never a test map."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from demo_rl.agents import SCRIPTED_DRIVERS
from demo_rl.data.h5io import episode_ids, open_h5
from demo_rl.data.h5io import read_metadata as _read_metadata
from demo_rl.drivers.human import HumanModelConfig
from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.maps.builtin import TEST_MAPS, builtin_map, resolve_map
from demo_rl.maps.model import MazeMap
from demo_rl.vehicles import check_vehicle

MAX_DEMO_SEED = 10_000_000
"""Demo map seeds must be below this: they are training data, and evaluation map seeds start at 10,000,000."""
HUMAN_MODEL = "human-model"
"""The driver name of the human model: its episodes' ``driver`` and, by default, ``participant``."""


def resolve_demo_map(spec: str | Path) -> MazeMap:
    """The fixed map of ``spec`` (built-in name or JSON file), refusing the test maps D and E.

    Raises:
        ConfigError: if ``spec`` names a test map or a file holds a test map's geometry.
        MapError: if the map cannot be loaded.
    """
    text = str(spec)
    if text.upper() in TEST_MAPS:
        raise ConfigError(
            f"map {text} is a test map ({', '.join(TEST_MAPS)}): demonstrations are training data and must never "
            "use them"
        )
    m = resolve_map(spec)
    geometry = _geometry(m)
    for name in TEST_MAPS:
        if geometry == _geometry(builtin_map(name)):
            raise ConfigError(f"{text} has the geometry of test map {name}: demonstrations must never use it")
    return m


def _geometry(m: MazeMap) -> dict[str, Any]:
    d = m.to_dict()
    d.pop("name", None)
    d.pop("description", None)
    return d


def check_arguments(
    path: Path,
    vehicle: str,
    episodes: int,
    difficulty: float | None,
    seed: int,
    map_spec: str | Path | None,
    max_retries: int,
    append: bool,
) -> MazeMap | None:
    """Check the arguments (cheap checks first); return the fixed map, if any."""
    check_vehicle(vehicle)
    if episodes < 1:
        raise ConfigError(f"episodes must be at least 1, got {episodes}")
    if max_retries < 1:
        raise ConfigError(f"max_retries must be at least 1, got {max_retries}")
    if not 0 <= seed <= MAX_DEMO_SEED - episodes:  # seeds seed .. seed + episodes - 1 stay below the limit
        raise ConfigError(
            f"seed must be in [0, {MAX_DEMO_SEED - episodes:,}] for {episodes} episodes (demo seeds stay below "
            f"{MAX_DEMO_SEED:,}), got {seed}"
        )
    if path.exists() and not append:
        raise DemoFileError(f"{path} already exists; use --append to add episodes to it, or choose another file")
    if path.exists() and not path.is_file():
        raise DemoFileError(f"{path} is not a file")
    if map_spec is None:
        if difficulty is not None and not 0.0 <= difficulty <= 1.0:
            raise ConfigError(f"difficulty must be in [0, 1], got {difficulty}")
        return None
    if difficulty is not None:
        raise ConfigError("a difficulty applies to random maps only; give either a map or a difficulty")
    return resolve_demo_map(map_spec)


def check_driver(driver: str, config: HumanModelConfig | None, quantise: bool | None) -> bool:
    """Check the driver's settings; return whether its actions are quantised."""
    if driver not in SCRIPTED_DRIVERS:
        raise ConfigError(f"unknown driver {driver!r} (known: {', '.join(SCRIPTED_DRIVERS)})")
    if driver != HUMAN_MODEL:
        if config is not None:
            raise ConfigError(f"a driver config applies to the {HUMAN_MODEL} driver only, not to {driver!r}")
        return bool(quantise)
    if quantise is False:
        raise ConfigError(f"the {HUMAN_MODEL} driver is a keyboard driver: its actions are always quantised")
    return True


def check_appendable(path: Path, description: str) -> set[int]:
    """Check that an existing file was generated with the same settings; return the seeds of its episodes."""
    with open_h5(path, "r") as f:
        meta = _read_metadata(f, str(path))
        if meta.description != description:
            raise DemoFileError(
                f"{path}: cannot append, it was not generated with these settings (vehicle, driver, quantisation, "
                "infos, failures kept or not); write a new file"
            )
        ids, _ = episode_ids(f)
        groups = [f[f"episode_{i}"] for i in ids]
        return {int(g.attrs["seed"]) for g in groups if "seed" in g.attrs}


__all__ = ["HUMAN_MODEL", "MAX_DEMO_SEED", "check_appendable", "check_arguments", "check_driver", "resolve_demo_map"]
