"""Options that several commands share, declared once: ``--trust-model``, ``--skip-damaged``, ``--map`` and
``--difficulty``."""

from __future__ import annotations

from typing import Annotated, Any

import typer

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

Difficulty = Annotated[float, typer.Option(min=0.0, max=1.0, help="Difficulty of random maps, 0 (easy) to 1 (hard).")]
"""``--difficulty`` of the random maps of the record and watch pages."""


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
