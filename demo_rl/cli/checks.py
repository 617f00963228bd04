"""Checks of numeric command-line options, each failing with a one-line :class:`ConfigError` naming the option.

typer's own ``min=`` / ``max=`` bounds give a boxed multi-line usage error; these keep bad input to one line
(``error: --steps must be at least 1, got 0``) and run before a command writes anything.
"""

from __future__ import annotations

import math

from demo_rl.errors import ConfigError


def at_least(option: str, value: float | None, low: float) -> None:
    """Require ``value >= low`` (``None``, an option left out, passes).

    Args:
        option: The option's name as typed, e.g. ``--steps``.
        value: The given value.
        low: The smallest allowed value.

    Raises:
        ConfigError: If ``value`` is below ``low`` or not a number.
    """
    if value is not None and not (math.isfinite(value) and value >= low):
        raise ConfigError(f"{option} must be at least {low:g}, got {value:g}")


def positive(option: str, value: float | None) -> None:
    """Require ``value > 0`` (``None`` passes).

    Args:
        option: The option's name as typed.
        value: The given value.

    Raises:
        ConfigError: If ``value`` is not a positive number.
    """
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{option} must be a positive number, got {value:g}")


def fraction(option: str, value: float | None) -> None:
    """Require ``0 <= value <= 1`` (``None`` passes).

    Args:
        option: The option's name as typed.
        value: The given value.

    Raises:
        ConfigError: If ``value`` is outside [0, 1].
    """
    if value is not None and not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ConfigError(f"{option} must be in [0, 1], got {value:g}")


__all__ = ["at_least", "fraction", "positive"]
