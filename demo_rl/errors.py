"""The one exception hierarchy of demo-rl.

Every error a user can cause (a broken map file, a corrupt demo file, an unknown config key, a NaN action)
raises a subclass of :class:`DemoRLError` whose message is a single line that names the problem. The CLI
turns these into that line on stderr and a non-zero exit code, never a traceback.
"""

from __future__ import annotations


class DemoRLError(Exception):
    """Base class of all user-facing demo-rl errors."""


class MapError(DemoRLError):
    """A map file or map description is malformed or invalid."""


class PlanningError(DemoRLError):
    """The path planner could not connect start and goal (e.g. the goal is unreachable)."""


class ConfigError(DemoRLError):
    """A configuration (YAML file, CLI option, keyword argument) is invalid or has unknown keys."""


class InvalidAction(DemoRLError, ValueError):
    """An action passed to an environment is outside its space or not finite."""


class DemoFileError(DemoRLError):
    """A demonstration (HDF5) file is corrupt, truncated, of the wrong schema or mismatched."""


class ModelError(DemoRLError):
    """A saved model cannot be loaded or does not match the environment it is used with."""


class RecordError(DemoRLError):
    """The recording server could not start or run (e.g. port in use)."""


class CellError(DemoRLError):
    """One or more cells of an ablation failed (the others finished and are kept)."""


class OutputError(DemoRLError):
    """An output file (checkpoint, demo file, results, plot) could not be written, e.g. the disk is full; the
    message says what was kept."""
