"""Small helpers for the text the commands print (a leaf module: any layer may import it)."""

from __future__ import annotations


def plural(count: int, singular: str, plural_form: str | None = None) -> str:
    """``count`` and the noun in the right number: ``1 crash``, ``2 crashes``, ``0 episodes``.

    Args:
        count: How many.
        singular: The noun for one (``crash``, ``episode``).
        plural_form: The noun for several; default: ``singular`` + ``es`` after s/sh/ch/x/z, else + ``s``.

    Returns:
        ``"<count> <noun>"``.
    """
    if count == 1:
        return f"{count} {singular}"
    if plural_form is None:
        plural_form = singular + ("es" if singular.endswith(("s", "sh", "ch", "x", "z")) else "s")
    return f"{count} {plural_form}"


__all__ = ["plural"]
