"""One recorded episode in memory, its consistency checks and its conversion to an imitation trajectory.

An :class:`Episode` holds ``T`` steps: ``T + 1`` observations (the reset observation first, as imitation's
``Trajectory`` wants), ``T`` actions, rewards, termination and truncation flags, optionally ``T`` rows of raw
key states and ``T + 1`` rows per recorded info key (row 0 is the reset info, as in Minari), plus what is
needed to replay it (map, seed) and to analyse it (participant, driver, difficulty, success, simulated time).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from demo_rl.data.assist import assist_problem
from demo_rl.data.perturb import perturb_problem
from demo_rl.data.schema import DemoMetadata

if TYPE_CHECKING:
    from imitation.data.types import TrajectoryWithRew

ACTION_TOLERANCE = 1e-6
"""How far (absolute) an action may lie outside the action space bounds before it is rejected."""


@dataclass(frozen=True, eq=False)
class Episode:
    """One episode of ``T`` steps.

    Attributes:
        observations: ``(T + 1, *obs_shape)``, the reset observation first.
        actions: ``(T, *action_shape)``.
        rewards: ``(T,)`` float64.
        terminations: ``(T,)`` bool, ``terminated`` as returned by ``env.step``.
        truncations: ``(T,)`` bool, ``truncated`` as returned by ``env.step``.
        success: whether the goal was reached.
        time_s: simulated duration of the episode (s).
        map_spec: the map's name (a built-in map) or its full JSON text, enough to replay the episode.
        driver: who produced the actions: ``"human"``, ``"heuristic"``, a policy name, ...
        participant: pseudonymous id of the human (empty for scripted drivers).
        seed: the ``reset(seed=...)`` seed, if any.
        difficulty: difficulty of a generated map, if any.
        key_states: ``(T, K)`` uint8 raw key states (1 = pressed) in the order of the file's ``key_names``, or
            ``None`` when the driver used no keys.
        infos: recorded info keys, each ``(T + 1, ...)`` float64 with row 0 from ``reset``; empty if none.
        interventions: ``(T,)`` uint8 of an assisted episode, 1 where the person drove (the applied action is
            theirs), 0 where the agent did; ``None`` for a file without assistance.
        agent_actions: ``(T, *action_shape)`` of an assisted episode, the agent's proposed action at every step
            (the applied one where ``interventions`` is 0); ``None`` without assistance.
        applied_actions: ``(T, *action_shape)`` of a perturbed episode (``--perturb``), the action the env
            stepped with; ``actions`` then holds the demonstrator's own (the label); ``None`` without perturbation.
        perturbed: ``(T,)`` uint8 of a perturbed episode, 1 exactly where ``applied_actions`` differs from
            ``actions``; ``None`` without perturbation.
        recorded_utc: when the episode was finished, UTC ISO 8601.
        index: the episode id in its file (``episode_{index}``); ``-1`` before it is written.
        source: the file the episode was read from; empty before it is written.
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    success: bool
    time_s: float
    map_spec: str
    driver: str
    participant: str = ""
    seed: int | None = None
    difficulty: float | None = None
    key_states: np.ndarray | None = None
    infos: Mapping[str, np.ndarray] = field(default_factory=dict)
    interventions: np.ndarray | None = None
    agent_actions: np.ndarray | None = None
    applied_actions: np.ndarray | None = None
    perturbed: np.ndarray | None = None
    recorded_utc: str = ""
    index: int = -1
    source: str = ""

    @property
    def num_steps(self) -> int:
        """The number of steps ``T`` (actions)."""
        return len(self.actions)

    @property
    def map_name(self) -> str:
        """A short label of the map: the name itself, or the ``"name"`` of an inline JSON map."""
        return map_label(self.map_spec)

    def to_trajectory(self) -> TrajectoryWithRew:
        """Convert to imitation's ``TrajectoryWithRew`` (float32 obs, acts, rews; ``terminal`` = terminated).

        ``infos`` is ``None`` when no info keys were recorded, else one dict per step (rows ``1..T``).
        """
        from imitation.data.types import TrajectoryWithRew

        infos = None
        if self.infos:
            infos = np.empty(self.num_steps, dtype=object)
            for t in range(self.num_steps):
                infos[t] = {k: _scalar(v[t + 1]) for k, v in self.infos.items()}
        return TrajectoryWithRew(
            obs=np.asarray(self.observations, dtype=np.float32),
            acts=np.asarray(self.actions, dtype=np.float32),
            infos=infos,
            terminal=bool(self.terminations[-1]),
            rews=np.asarray(self.rewards, dtype=np.float32),
        )


def map_label(map_spec: str) -> str:
    """Return a short label of a map spec: the name, or an inline JSON map's ``"name"`` or ``"<inline>"``."""
    text = map_spec.strip()
    if not text.startswith("{"):
        return text
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        return "<inline>"
    name = data.get("name") if isinstance(data, dict) else None
    return str(name) if name else "<inline>"


def episode_problem(ep: Episode, meta: DemoMetadata) -> str | None:
    """Return a one-line description of the first inconsistency of ``ep`` with ``meta``, or ``None``.

    Checks shapes against the declared spaces, ``len(observations) == len(actions) + 1``, per-step lengths,
    finiteness of observations, actions and rewards, and actions within the action space.
    """
    obs_shape = tuple(meta.observation_space.shape)
    act_shape = tuple(meta.action_space.shape)
    obs, acts = ep.observations, ep.actions
    if obs.ndim != 1 + len(obs_shape) or obs.shape[1:] != obs_shape:
        return f"observations have shape {obs.shape}, expected (T+1, {', '.join(map(str, obs_shape))})"
    if acts.ndim != 1 + len(act_shape) or acts.shape[1:] != act_shape:
        return f"actions have shape {acts.shape}, expected (T, {', '.join(map(str, act_shape))})"
    steps = len(acts)
    if steps == 0:
        return "the episode has no steps"
    if len(obs) != steps + 1:
        return f"{len(obs)} observations for {steps} actions (expected actions + 1)"
    for name in ("rewards", "terminations", "truncations"):
        arr = getattr(ep, name)
        if arr.shape != (steps,):
            return f"{name} have shape {arr.shape}, expected ({steps},)"
    if ep.key_states is not None and ep.key_states.shape != (steps, len(meta.key_names)):
        return f"key_states have shape {ep.key_states.shape}, expected ({steps}, {len(meta.key_names)})"
    if set(ep.infos) != set(meta.info_keys):
        return f"infos have keys {sorted(ep.infos)}, expected {sorted(meta.info_keys)}"
    for key, arr in ep.infos.items():
        if len(arr) != steps + 1:
            return f"infos/{key} has {len(arr)} rows, expected {steps + 1}"
    problem = assist_problem(ep, meta) or perturb_problem(ep, meta)
    if problem is not None:
        return problem
    for name, arr in (("observations", obs), ("actions", acts), ("rewards", ep.rewards)):
        bad = _first_bad_row(~np.isfinite(arr))
        if bad is not None:
            return f"{name} contain NaN or inf at row {bad}"
    low, high = meta.action_space.low, meta.action_space.high
    outside = (acts < low - ACTION_TOLERANCE) | (acts > high + ACTION_TOLERANCE)
    bad = _first_bad_row(outside)
    if bad is not None:
        return (
            f"action {np.round(acts[bad], 4).tolist()} at step {bad} is outside the action space "
            f"[{float(np.min(low)):g}, {float(np.max(high)):g}]"
        )
    return None


def _first_bad_row(mask: np.ndarray) -> int | None:
    """Return the index of the first row of ``mask`` with any True entry, or ``None``."""
    rows = mask.reshape(len(mask), -1).any(axis=1) if mask.ndim > 1 else mask
    hits = np.flatnonzero(rows)
    return int(hits[0]) if hits.size else None


def _scalar(value: Any) -> Any:
    """Return a 0-d array as a Python number and other arrays unchanged."""
    arr = np.asarray(value)
    return arr.item() if arr.ndim == 0 else arr


__all__ = ["ACTION_TOLERANCE", "Episode", "episode_problem", "map_label"]
