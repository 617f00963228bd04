"""Checks of numeric command-line options, each failing with a one-line :class:`ConfigError` naming the option.

typer's own ``min=`` / ``max=`` bounds give a boxed multi-line usage error; these keep bad input to one line
(``error: --steps must be at least 1, got 0``) and run before a command writes anything.
"""

from __future__ import annotations

import math
from pathlib import Path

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


FILE_SUFFIXES = (".png", ".jpg", ".jpeg", ".svg", ".pdf", ".mp4", ".gif", ".webm", ".avi")
"""Endings that name a picture or video file, not a folder."""


def output_folder(option: str, path: Path | None, what: str) -> None:
    """Require ``path`` to be usable as an output folder of several files, and create it, before a run.

    The convention of every option that writes several pictures or videos (``evaluate --plot DIR``,
    ``--video DIR``): the path is a folder. A path ending in a file suffix (``plot.png``) or an existing file
    fails at once, instead of after the run.

    Args:
        option: The option's name as typed, e.g. ``--plot``.
        path: The given path (``None``: the option was left out, nothing to check).
        what: What goes in the folder, for the message (``one PNG per map and agent``).

    Raises:
        ConfigError: If ``path`` names a file or cannot be created as a folder.
    """
    if path is None:
        return
    if path.suffix.lower() in FILE_SUFFIXES and not path.is_dir():
        raise ConfigError(
            f"{option} takes a folder ({what} go in it), got the file name {path}; e.g. {option} {path.with_suffix('')}"
        )
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path}: a file of that name exists; {option} takes a folder ({what} go in it)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{option} {path}: cannot create the folder ({exc.strerror or exc})") from None


def output_picture(option: str, path: Path | None) -> None:
    """Require ``path`` to be a PNG file name whose folder exists or can be made, before a run.

    The convention of every option that writes one picture (``maps show --out FILE.png``, ``maps reference
    --plot FILE.png``): the path is the file.

    Args:
        option: The option's name as typed.
        path: The given path (``None`` passes).

    Raises:
        ConfigError: If ``path`` does not end in ``.png``, is an existing folder, or its folder cannot be made.
    """
    if path is None:
        return
    if path.is_dir():
        raise ConfigError(f"{option} takes a PNG file name, got the folder {path}; e.g. {option} {path / 'map.png'}")
    if path.suffix.lower() != ".png":
        raise ConfigError(f"{option} takes a PNG file name ending in .png, got {path}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{option} {path}: cannot create its folder ({exc.strerror or exc})") from None


__all__ = ["FILE_SUFFIXES", "at_least", "fraction", "output_folder", "output_picture", "positive"]
