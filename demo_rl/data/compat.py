"""Checking that demonstrations fit the env a policy is trained in (called by pretraining and fine-tuning).

:func:`check_compatible` compares a file's metadata with a live env: env id (with its version), observation
space, action space and, when known, the observation layout. The first mismatch raises a one-line
:class:`~demo_rl.errors.DemoFileError` naming it; env kwargs may differ (e.g. another set of maps).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium

from demo_rl.data.schema import DemoMetadata, describe_space, layout_from_dicts, layout_mismatch
from demo_rl.errors import DemoFileError


def check_compatible(
    meta: DemoMetadata,
    env: Any,
    *,
    observation_layout: Sequence[Any] | None = None,
) -> None:
    """Raise if demos described by ``meta`` cannot be used with ``env``.

    Args:
        meta: the demo file's metadata (``DemoFile.metadata`` or :func:`~demo_rl.data.read_metadata`).
        env: a Gymnasium env (possibly wrapped) or an SB3 ``VecEnv``; anything with ``observation_space`` and
            ``action_space``. Its id is read from ``env.spec`` when available.
        observation_layout: the env's observation layout; by default ``env.unwrapped.observation_layout`` if
            the env has one, else the layout is not compared.

    Raises:
        DemoFileError: naming the first mismatch (env id, observation space, action space or layout).
    """
    env_id = _env_id(env)
    if env_id is not None and env_id != meta.env_id:
        raise DemoFileError(f"env id mismatch: the demos were recorded in {meta.env_id!r}, the env is {env_id!r}")
    for what, demo_space, env_space in (
        ("observation", meta.observation_space, env.observation_space),
        ("action", meta.action_space, env.action_space),
    ):
        if not isinstance(env_space, gymnasium.spaces.Box) or env_space != demo_space:
            raise DemoFileError(
                f"{what} space mismatch: demos have {describe_space(demo_space)}, "
                f"the env has {describe_space(env_space)}"
            )
    if observation_layout is None:
        unwrapped = getattr(env, "unwrapped", None)
        observation_layout = getattr(unwrapped, "observation_layout", None) if unwrapped is not None else None
    if observation_layout is not None:
        env_layout = layout_from_dicts(observation_layout)
        diff = layout_mismatch(meta.observation_layout, env_layout)
        if diff is not None:
            raise DemoFileError(f"observation layout mismatch (demos vs env): {diff}")


def _env_id(env: Any) -> str | None:
    """Return the env's registered id, or ``None`` if it has no spec (an SB3 VecEnv is asked for env 0's)."""
    spec = getattr(env, "spec", None)
    if spec is None and hasattr(env, "get_attr"):
        try:
            spec = env.get_attr("spec", indices=[0])[0]
        except Exception:  # a VecEnv whose envs cannot report a spec: skip the id check
            spec = None
    return getattr(spec, "id", None)


__all__ = ["check_compatible"]
