"""``--trust-model``: the one option that lets a command load model zips without a model card (with pickle)."""

from __future__ import annotations

from typing import Annotated

import typer

TrustModel = Annotated[
    bool,
    typer.Option(
        "--trust-model",
        help="Also load model zips without a demo-rl model card, with pickle: this runs code from the file.",
    ),
]
"""The option's type for a command's signature (``trust_model: TrustModel = False``)."""


def apply_trust_model(trust_model: bool) -> None:
    """Let the rest of this command load card-less zips with pickle, if the user passed ``--trust-model``."""
    if trust_model:
        from demo_rl.policies.loader import trust_pickles

        trust_pickles()
