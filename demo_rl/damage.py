"""Whether readers skip damaged demo episodes: the training commands' ``--skip-damaged`` (a leaf module, so
the CLI can scope the setting to one command without importing h5py).

By default a demo file with a damaged finished episode is refused (:func:`demo_rl.data.reader.load_demos`).
The setting lives in a context variable for the command's own process and, when a command propagates it, in
the environment variable :data:`ENV_VAR`, which the worker processes of ``ablate`` inherit.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from collections.abc import Iterator

SKIP_DAMAGED_FLAG = "--skip-damaged"
"""The option of the training commands that skips damaged episodes (named in the error that refuses them)."""

ENV_VAR = "DEMO_RL_SKIP_DAMAGED"
"""Set to ``1`` by :func:`skip_damaged` with ``propagate``: worker processes skip damaged episodes too."""

_SKIP: contextvars.ContextVar[bool] = contextvars.ContextVar("demo_rl_skip_damaged", default=False)


def skipping() -> bool:
    """Whether damaged finished episodes are skipped (instead of refusing the file) in this context."""
    return _SKIP.get() or os.environ.get(ENV_VAR) == "1"


@contextlib.contextmanager
def skipping_damaged(enabled: bool = True) -> Iterator[None]:
    """Within the block, readers skip damaged episodes when ``enabled``; the environment variable is restored
    on exit, so a command's ``--skip-damaged`` lasts for that command only."""
    token = _SKIP.set(enabled)
    before = os.environ.pop(ENV_VAR, None)
    try:
        yield
    finally:
        _SKIP.reset(token)
        os.environ.pop(ENV_VAR, None)
        if before is not None:
            os.environ[ENV_VAR] = before


def skip_damaged(*, propagate: bool = False) -> None:
    """Skip damaged episodes for the rest of the current context (a command's ``--skip-damaged``); with
    ``propagate``, in the worker processes it starts as well."""
    _SKIP.set(True)
    if propagate:
        os.environ[ENV_VAR] = "1"


__all__ = ["ENV_VAR", "SKIP_DAMAGED_FLAG", "skip_damaged", "skipping", "skipping_damaged"]
