"""Options that several commands share, declared once: ``--vehicle``, ``--seed``, ``--difficulty``, ``--map``,
``--out``, ``--trust-model`` and ``--skip-damaged``.

A command declares ``vehicle: VehicleOption = DEFAULT_VEHICLE`` (or ``seed: Seed = 0``, ...) and gets the same
name, help text, choices and check as every other command. The vehicle choices come from
:data:`demo_rl.vehicles.VEHICLES` (a third vehicle there is a third choice here); ``--seed`` and
``--difficulty`` are checked as they are parsed, so a bad value is one ``error:`` line before anything runs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import typer

from demo_rl.errors import ConfigError
from demo_rl.vehicles import VEHICLES

if TYPE_CHECKING:
    VehicleName = str
    VehicleOrAllName = str
else:
    VehicleName = Literal[VEHICLES]
    """The registry's vehicles as a typer choice (``--help`` lists them: ``<car|drone>``)."""
    VehicleOrAllName = Literal[(*VEHICLES, "all")]
    """The same and ``all``, for commands that run every vehicle by default."""

DEFAULT_VEHICLE: str = VEHICLES[0]
"""``--vehicle`` when not given: the registry's first vehicle."""
DEFAULT_DIFFICULTY = 0.5
"""``--difficulty`` of the random maps one drives, watches or evaluates, when not given."""


def _check_seed(value: int | None) -> int | None:
    if value is not None and value < 0:
        raise ConfigError(f"seed must be ≥ 0, got {value}")
    return value


def _check_difficulty(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ConfigError(f"difficulty must be in [0, 1], got {value}")
    return value


VehicleOption = Annotated[VehicleName, typer.Option("--vehicle", help="Vehicle.")]
"""``--vehicle`` (``vehicle: VehicleOption = DEFAULT_VEHICLE``); the value is the vehicle's name."""

VehicleOrAllOption = Annotated[VehicleOrAllName, typer.Option("--vehicle", help="Vehicle, or all of them.")]
"""``--vehicle`` of the commands that run every vehicle unless told one (``maps check``, ``bench agents``)."""

Seed = Annotated[
    int, typer.Option("--seed", metavar="S", callback=_check_seed, help="Seed (≥ 0): the same seed, the same result.")
]
"""``--seed`` with a default (``seed: Seed = 0``); what it seeds is in the command's help."""

SeedOrNone = Annotated[
    int | None,
    typer.Option(
        "--seed",
        metavar="S",
        callback=_check_seed,
        help="Seed (≥ 0; default 0, or the config file's seed).",
        show_default=False,
    ),
]
"""``--seed`` of a run with a config file or recipe (``seed: SeedOrNone = None``: the file's seed, else 0)."""

SessionSeed = Annotated[
    int | None,
    typer.Option(
        "--seed",
        metavar="S",
        callback=_check_seed,
        help="Seed (≥ 0) of the episode seeds: the same seed, the same maps (default: new ones every session).",
        show_default=False,
    ),
]
"""``--seed`` of the record and watch pages (``seed: SessionSeed = None``: fresh entropy)."""

Difficulty = Annotated[
    float,
    typer.Option(
        "--difficulty", metavar="D", callback=_check_difficulty, help="Difficulty of random maps, 0 (easy) to 1 (hard)."
    ),
]
"""``--difficulty`` of random maps (``difficulty: Difficulty = DEFAULT_DIFFICULTY``)."""

DifficultyOrNone = Annotated[
    float | None,
    typer.Option(
        "--difficulty",
        metavar="D",
        callback=_check_difficulty,
        help="Difficulty of random maps, 0 (easy) to 1 (hard).",
        show_default=False,
    ),
]
"""``--difficulty`` that may be left out (the command's help says what happens then)."""

PerturbLevel = Annotated[
    float,
    typer.Option(
        "--perturb",
        metavar="LEVEL",
        min=0.0,
        max=1.0,
        help="Perturb the applied action now and then (DART): the file keeps the driver's own action as the "
        "label, the applied one and a flag per step. LEVEL 0-1 scales rate and size; 0 is off.",
    ),
]
"""``--perturb`` of the commands that record demos (``perturb: PerturbLevel = 0.0``)."""

RunDir = Annotated[Path, typer.Option("--out", metavar="RUN", help="Run folder to write.")]
"""``--out`` of the training commands: the run folder (``out: RunDir``)."""

DemoFileOut = Annotated[
    Path,
    typer.Option(
        "--out", metavar="FILE.h5", help="Demo file to write (HDF5; the command's help says when it appends)."
    ),
]
"""``--out`` of the commands that write a demo file."""

TrustModel = Annotated[
    bool,
    typer.Option(
        "--trust-model",
        help="Also load model zips without a demo-rl model card, with pickle: this runs code from the file.",
    ),
]
"""The option's type for a command's signature (``trust_model: TrustModel = False``)."""


SkipDamaged = Annotated[
    bool,
    typer.Option(
        "--skip-damaged",
        help="Train on the readable episodes of demo files that hold damaged ones (it says how many it skipped); "
        "without it such a file is refused.",
    ),
]
"""The training commands' ``--skip-damaged`` (``skip_damaged: SkipDamaged = False``)."""


def apply_skip_damaged(skip: bool, *, propagate: bool = False) -> None:
    """Let the rest of this command (and, with ``propagate``, its worker processes) skip damaged demo episodes."""
    if skip:
        from demo_rl.damage import skip_damaged

        skip_damaged(propagate=propagate)


def apply_input_options(trust_model: bool, skip_damaged: bool) -> None:
    """:func:`apply_trust_model` and :func:`apply_skip_damaged` of a command that takes both."""
    apply_trust_model(trust_model)
    apply_skip_damaged(skip_damaged)


MapSpec = Annotated[
    str,
    typer.Option(
        "--map",
        metavar="NAME|PATH|random",
        help="Built-in map (A–E), a map JSON file, or 'random' for a new random map every episode.",
    ),
]
"""``--map`` of the record and watch pages (``map_spec: MapSpec = "random"``)."""


def apply_trust_model(trust_model: bool) -> None:
    """Let the rest of this command load card-less zips with pickle, if the user passed ``--trust-model``."""
    if trust_model:
        from demo_rl.policies.loader import trust_pickles

        trust_pickles()


def init_observation(init: str | None, raw: dict[str, Any], current: Any) -> Any:
    """The observation a run starting from ``init`` should use when its config file (``raw``) has no
    ``observation`` block: the model card's, if it differs from ``current`` (one line says so); else None."""
    if init is None or "observation" in raw:
        return None
    from demo_rl.policies.loader import policy_card

    card = policy_card(init)
    if card is None or card.observation == current:
        return None
    typer.echo(f"observation from the --init policy's card: {card.observation.describe()}")
    return card.observation
