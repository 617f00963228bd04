"""Writing demo files episode by episode, safely against a killed recorder.

:class:`DemoWriter` keeps the current episode in memory (``add_step`` appends to Python lists) and touches the
file only when the episode ends: :meth:`DemoWriter.end_episode` writes the whole ``episode_{id}`` group, marks
it ``complete``, updates the root counters and closes the file. The file is therefore closed and consistent
between episodes: killing the process (even with SIGKILL) while an episode is being driven loses only that
unfinished episode. By default the write itself is atomic too: it goes to a copy of the file that is renamed
over the original (:mod:`demo_rl.data.commit`), because HDF5 has no journal and a kill in the middle of an
in-place write can leave a file that no longer opens. With ``atomic=False`` (large generated files) the writer
appends in place; a group of an interrupted write then lacks ``complete``, readers ignore it and the next
writer removes it.

Typical use, by the browser recorder or a scripted generator::

    meta = DemoMetadata.for_env(env, observation_layout=layout, control_rate_hz=20.0,
                                key_names=("up", "down", "left", "right"))
    with DemoWriter("demos/alice.h5", meta) as w:   # creates the file, or appends to a matching one
        obs, info = env.reset(seed=seed)
        w.begin_episode(obs, map_spec="A", seed=seed, participant="alice", driver="human")
        while True:
            obs, reward, terminated, truncated, info = env.step(action)
            w.add_step(action, obs, reward, terminated, truncated, keys=pressed)
            if terminated or truncated:
                break
        w.end_episode(success=info["success"], time_s=info["time_s"])   # committed to the file

``discard_episode()`` drops the episode in progress (the user restarts it). The writer is not thread-safe: one
loop owns it.
"""

from __future__ import annotations

import json
import math
import os
import types
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, SupportsFloat

import h5py
import numpy as np

from demo_rl.data.assist import assist_step
from demo_rl.data.commit import remove_stale_partials, transaction
from demo_rl.data.episode import ACTION_TOLERANCE, Episode, episode_problem
from demo_rl.data.h5io import episode_ids, open_h5, read_metadata, write_episode
from demo_rl.data.perturb import perturb_step, perturbed_flags
from demo_rl.data.schema import DemoMetadata, metadata_mismatch, utc_now
from demo_rl.errors import DemoFileError
from demo_rl.runinfo import disk_full_errno


@dataclass
class _Buffer:
    """The episode in progress (mutable, private to the writer)."""

    map_spec: str
    driver: str
    participant: str
    seed: int | None
    difficulty: float | None
    observations: list[np.ndarray]
    actions: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminations: list[bool] = field(default_factory=list)
    truncations: list[bool] = field(default_factory=list)
    keys: list[np.ndarray] = field(default_factory=list)
    infos: dict[str, list[np.ndarray]] = field(default_factory=dict)
    with_keys: bool | None = None
    assist: list[tuple[int, np.ndarray]] = field(default_factory=list)
    applied: list[np.ndarray] = field(default_factory=list)

    @property
    def done(self) -> bool:
        return bool(self.terminations) and (self.terminations[-1] or self.truncations[-1])


class DemoWriter:
    """Create or append to a demo file, one finished episode at a time.

    Args:
        path: the HDF5 file. It is created (with the metadata and no episodes) if it does not exist.
        metadata: what the file describes. An existing file must match it on the env id, env config, spaces,
            observation layout, control rate, key names and info keys.
        overwrite: replace an existing file instead of appending to it.
        atomic: commit each episode by writing a copy of the file and renaming it over the original (see
            :mod:`demo_rl.data.commit`), so that even a kill during the write cannot damage the file. Pass
            false to write in place (faster for large generated files; a kill during the write can then
            damage the file).

    Raises:
        DemoFileError: if the existing file is not a valid demo file or does not match ``metadata``.
    """

    def __init__(
        self,
        path: str | Path,
        metadata: DemoMetadata,
        *,
        overwrite: bool = False,
        atomic: bool = True,
    ) -> None:
        self._path = Path(path)
        self._atomic = atomic
        self._buf: _Buffer | None = None
        self._closed = False
        self._path.parent.mkdir(parents=True, exist_ok=True)
        if atomic:
            remove_stale_partials(self._path)
        if overwrite or not self._path.exists():
            try:
                with transaction(self._path, create=True, atomic=atomic) as f:
                    f.attrs.update(metadata.to_attrs())
                    f.attrs["total_episodes"] = 0
                    f.attrs["total_steps"] = 0
            except OSError as exc:  # e.g. disk full
                raise DemoFileError(self._write_failure(exc, "create the file")) from None
            self._meta = metadata
            self._episodes, self._steps = 0, 0
            return
        with open_h5(self._path, "r") as f:
            existing = read_metadata(f, str(self._path))
            mismatch = metadata_mismatch(existing, metadata) or _perturbation_mismatch(existing, metadata)
            if mismatch is not None:
                raise DemoFileError(f"{self._path}: cannot append, {mismatch}")
            ids, _ = episode_ids(f)
            _check_contiguous(ids, str(self._path))
            self._episodes = len(ids)
            self._steps = sum(int(f[f"episode_{i}"].attrs["total_steps"]) for i in ids)
        self._meta = existing

    # ----------------------------------------------------------------------------------------- properties
    @property
    def path(self) -> Path:
        """The demo file."""
        return self._path

    @property
    def metadata(self) -> DemoMetadata:
        """The file's metadata (when appending, the existing file's, with its original creation time)."""
        return self._meta

    @property
    def episodes_written(self) -> int:
        """Finished episodes in the file (including those written before this writer was opened)."""
        return self._episodes

    @property
    def steps_written(self) -> int:
        """Steps of the finished episodes in the file."""
        return self._steps

    @property
    def in_episode(self) -> bool:
        """Whether an episode is in progress."""
        return self._buf is not None

    @property
    def episode_steps(self) -> int:
        """Steps recorded so far in the episode in progress (0 if none)."""
        return len(self._buf.actions) if self._buf is not None else 0

    # ----------------------------------------------------------------------------------------- recording
    def begin_episode(
        self,
        observation: Any,
        *,
        map_spec: str | Mapping[str, Any],
        driver: str,
        seed: int | None = None,
        difficulty: float | None = None,
        participant: str = "",
        info: Mapping[str, Any] | None = None,
    ) -> None:
        """Start an episode with the observation returned by ``env.reset``.

        Args:
            observation: the reset observation.
            map_spec: the map's name, or its JSON (text or a mapping), so the episode can be replayed.
            driver: ``"human"``, ``"heuristic"``, a policy name, ...
            seed: the seed passed to ``env.reset``.
            difficulty: the difficulty of a generated map.
            participant: pseudonymous id of the human driver.
            info: the reset ``info`` dict; required if the metadata declares ``info_keys``.

        Raises:
            RuntimeError: if an episode is already in progress or the writer is closed.
            DemoFileError: if the observation does not fit the observation space or an info key is missing.
        """
        self._check_open()
        if self._buf is not None:
            raise RuntimeError("an episode is in progress; call end_episode() or discard_episode() first")
        spec = map_spec if isinstance(map_spec, str) else _json_text(map_spec)
        if not spec:
            raise DemoFileError("begin_episode: map_spec is empty")
        buf = _Buffer(
            map_spec=spec,
            driver=str(driver),
            participant=str(participant),
            seed=None if seed is None else int(seed),
            difficulty=None if difficulty is None else float(difficulty),
            observations=[self._observation(observation, "reset")],
        )
        for key, value in self._info(info, "reset").items():
            buf.infos[key] = [value]
        self._buf = buf

    def add_step(
        self,
        action: Any,
        observation: Any,
        reward: SupportsFloat,
        terminated: bool,
        truncated: bool,
        *,
        keys: Any = None,
        info: Mapping[str, Any] | None = None,
        intervention: bool | None = None,
        agent_action: Any = None,
        applied_action: Any = None,
    ) -> None:
        """Record one ``env.step``: the action taken and what the env returned.

        Args:
            action: the action passed to ``env.step``.
            observation: the observation ``env.step`` returned.
            reward: the reward.
            terminated: ``terminated`` from ``env.step``.
            truncated: ``truncated`` from ``env.step``.
            keys: the raw key states behind the action, ``K`` values in ``key_names`` order (bool or 0/1);
                give them on every step of an episode or on none (scripted drivers).
            info: the step ``info`` dict; required if the metadata declares ``info_keys``.
            intervention: whether the person drove this step (assisted files only, then on every step).
            agent_action: the agent's proposed action (assisted files only, then on every step).
            applied_action: the action the env stepped with when it differs from ``action``, the label
                (perturbed files only, then on every step; the ``perturbed`` flag is derived from the two).

        Raises:
            RuntimeError: if no episode is in progress, it already ended, or the writer is closed.
            DemoFileError: for an action outside the action space or not finite, an observation of the wrong
                shape or not finite, a non-finite reward, or key states / infos that do not fit the metadata.
        """
        self._check_open()
        buf = self._buf
        if buf is None:
            raise RuntimeError("no episode in progress; call begin_episode() first")
        if buf.done:
            raise RuntimeError("the episode already terminated or was truncated; call end_episode()")
        t = len(buf.actions)
        act = self._action(action, t)
        obs = self._observation(observation, f"step {t}")
        if not math.isfinite(float(reward)):
            raise DemoFileError(f"step {t}: reward {reward} is not finite")
        key_row = self._keys(keys, buf, t)
        step_info = self._info(info, f"step {t}")
        assist = assist_step(self._meta, intervention, agent_action, t)
        applied = perturb_step(self._meta, act, applied_action, t)
        buf.actions.append(act)
        buf.observations.append(obs)
        buf.rewards.append(float(reward))
        buf.terminations.append(bool(terminated))
        buf.truncations.append(bool(truncated))
        if key_row is not None:
            buf.keys.append(key_row)
        for key, value in step_info.items():
            buf.infos[key].append(value)
        if assist is not None:
            buf.assist.append(assist)
        if applied is not None:
            buf.applied.append(applied)

    def end_episode(self, *, success: bool, time_s: float | None = None, truncate: bool = False) -> int:
        """Write the episode in progress to the file, flush and close it; return the episode id.

        Args:
            success: whether the goal was reached.
            time_s: simulated duration (s); defaults to ``steps / control_rate_hz``.
            truncate: mark the last step truncated (unless it already terminated or was truncated): the episode
                was ended early, e.g. by the driver, and is kept as an unfinished one.

        If the file cannot be written (disk full, file moved away), the episode stays in progress, so the
        caller may fix the problem and call ``end_episode`` again, or discard it.

        Raises:
            RuntimeError: if no episode is in progress or the writer is closed.
            DemoFileError: if the episode has no steps, or the file cannot be written.
        """
        self._check_open()
        buf = self._buf
        if buf is None:
            raise RuntimeError("no episode in progress; call begin_episode() first")
        if not buf.actions:
            raise DemoFileError("cannot end an episode with no steps; discard it instead")
        if truncate and not buf.done:
            buf.truncations[-1] = True
        steps = len(buf.actions)
        ep = Episode(
            observations=np.stack(buf.observations),
            actions=np.stack(buf.actions),
            rewards=np.asarray(buf.rewards, dtype=np.float64),
            terminations=np.asarray(buf.terminations, dtype=bool),
            truncations=np.asarray(buf.truncations, dtype=bool),
            success=bool(success),
            time_s=float(steps / self._meta.control_rate_hz if time_s is None else time_s),
            map_spec=buf.map_spec,
            driver=buf.driver,
            participant=buf.participant,
            seed=buf.seed,
            difficulty=buf.difficulty,
            key_states=np.stack(buf.keys) if buf.with_keys else None,
            infos={k: np.stack(v) for k, v in buf.infos.items()},
            interventions=np.array([i for i, _ in buf.assist], dtype=np.uint8) if buf.assist else None,
            agent_actions=np.stack([a for _, a in buf.assist]) if buf.assist else None,
            applied_actions=np.stack(buf.applied) if buf.applied else None,
            perturbed=perturbed_flags(np.stack(buf.actions), np.stack(buf.applied)) if buf.applied else None,
        )
        problem = episode_problem(ep, self._meta)
        if problem is not None:  # the per-step checks make this unreachable; keep the file clean regardless
            raise DemoFileError(f"end_episode: {problem}")
        try:
            with transaction(self._path, atomic=self._atomic, reserve=_room_for(ep)) as f:
                index, total_steps = int(f.attrs["total_episodes"]), int(f.attrs["total_steps"])
                if f"episode_{index}" in f:  # a leftover of an interrupted in-place write, or stale counters
                    index, total_steps = _repair(f, str(self._path))
                write_episode(f, index, ep, recorded_utc=utc_now())
                f.attrs["total_episodes"] = index + 1
                f.attrs["total_steps"] = total_steps + steps
        except (OSError, KeyError, RuntimeError) as exc:  # e.g. disk full, file moved away
            raise DemoFileError(self._write_failure(exc)) from None
        self._episodes, self._steps = index + 1, total_steps + steps
        self._buf = None
        return index

    def discard_episode(self) -> bool:
        """Drop the episode in progress without writing it; return whether there was one."""
        had = self._buf is not None
        self._buf = None
        return had

    def close(self) -> None:
        """Close the writer; an unfinished episode is dropped (with a warning if it has steps)."""
        self._close(warn=True)

    def __enter__(self) -> DemoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: types.TracebackType | None,
    ) -> None:
        self._close(warn=exc_type is None)

    # ----------------------------------------------------------------------------------------- helpers
    def _write_failure(self, exc: BaseException, action: str = "") -> str:
        """The one-line message of a failed commit (or, with ``action``, of the file's creation): for a full disk
        (or a file-size limit) just that, without HDF5's error stack; the file still holds every earlier episode
        (the commit is atomic or, in place, fails before HDF5 writes)."""
        code = disk_full_errno(exc)
        reason = os.strerror(code) if code is not None else (" ".join(str(exc).split()) or type(exc).__name__)[:300]
        what = "no space left to" if code is not None else "cannot"
        if action:
            return f"{self._path}: {what} {action} ({reason})"
        kept = f"the file keeps its {self._episodes} earlier episode(s)"
        return f"{self._path}: {what} write the episode, it is kept in memory ({reason}); {kept}"

    def _close(self, *, warn: bool) -> None:
        if warn and self._buf is not None and self._buf.actions:
            warnings.warn(
                f"DemoWriter closed with an unfinished episode of {len(self._buf.actions)} steps; it was dropped",
                stacklevel=3,
            )
        self._buf = None
        self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"the DemoWriter of {self._path} is closed")

    def _observation(self, observation: Any, where: str) -> np.ndarray:
        space = self._meta.observation_space
        obs = np.array(observation, dtype=space.dtype, copy=True)
        if obs.shape != space.shape:
            raise DemoFileError(f"{where}: observation has shape {obs.shape}, expected {space.shape}")
        if not np.all(np.isfinite(obs)):
            raise DemoFileError(f"{where}: observation contains NaN or inf")
        return obs

    def _action(self, action: Any, t: int) -> np.ndarray:
        space = self._meta.action_space
        act = np.array(action, dtype=space.dtype, copy=True)
        if act.shape != space.shape:
            raise DemoFileError(f"step {t}: action has shape {act.shape}, expected {space.shape}")
        if not np.all(np.isfinite(act)):
            raise DemoFileError(f"step {t}: action {act.tolist()} contains NaN or inf")
        if np.any(act < space.low - ACTION_TOLERANCE) or np.any(act > space.high + ACTION_TOLERANCE):
            raise DemoFileError(
                f"step {t}: action {act.tolist()} is outside the action space "
                f"[{float(np.min(space.low)):g}, {float(np.max(space.high)):g}]"
            )
        return act

    def _keys(self, keys: Any, buf: _Buffer, t: int) -> np.ndarray | None:
        given = keys is not None
        if given and not self._meta.key_names:
            raise DemoFileError(f"step {t}: keys given but the metadata declares no key_names")
        if buf.with_keys is None:
            buf.with_keys = given
        elif buf.with_keys != given:
            raise DemoFileError(f"step {t}: key states must be given on every step of an episode or on none")
        if not given:
            return None
        row = np.asarray(keys)
        k = len(self._meta.key_names)
        if row.shape != (k,):
            raise DemoFileError(f"step {t}: key states have shape {row.shape}, expected ({k},)")
        if not np.all((row >= 0) & (row <= 255)):
            raise DemoFileError(f"step {t}: key states must be 0/1 (or bool), got {row.tolist()}")
        return row.astype(np.uint8)

    def _info(self, info: Mapping[str, Any] | None, where: str) -> dict[str, np.ndarray]:
        wanted = self._meta.info_keys
        if not wanted:
            return {}
        if info is None:
            raise DemoFileError(f"{where}: info is required, the metadata declares info_keys {list(wanted)}")
        out = {}
        for key in wanted:
            if key not in info:
                raise DemoFileError(f"{where}: info has no key {key!r}")
            try:
                value = np.asarray(info[key], dtype=np.float64)
            except (TypeError, ValueError):
                raise DemoFileError(f"{where}: info[{key!r}] is not numeric") from None
            if self._buf is not None and key in self._buf.infos:
                first = self._buf.infos[key][0]
                if value.shape != first.shape:
                    raise DemoFileError(f"{where}: info[{key!r}] has shape {value.shape}, expected {first.shape}")
            out[key] = value
        return out


def _room_for(ep: Episode) -> int:
    """A bound on the bytes an episode adds to a file: its arrays and its map's JSON plus 4 kB of HDF5 structure
    per dataset (measured: the growth is at most 1.04 times that, from 1 to 3,000 steps, with and without infos),
    with a quarter and 16 kB to spare. An in-place commit allocates it before HDF5 writes, so that a full disk
    never fails a write inside HDF5 (:mod:`demo_rl.data.commit`)."""
    arrays = [ep.observations, ep.actions, ep.rewards, ep.terminations, ep.truncations, *ep.infos.values()]
    if ep.key_states is not None:
        arrays.append(ep.key_states)
    raw = sum(np.asarray(a).nbytes for a in arrays) + len(ep.map_spec.encode()) + 4096 * len(arrays)
    return raw + raw // 4 + 16384


def _repair(f: h5py.File, where: str) -> tuple[int, int]:
    """Remove groups of interrupted writes, recount the episodes and steps, store and return the counts.

    Raises:
        DemoFileError: if the complete episode ids are not ``0..N-1`` or a leftover cannot be removed.
    """
    ids, incomplete = episode_ids(f)
    for name in incomplete:
        try:
            del f[name]
        except (KeyError, OSError, RuntimeError) as exc:
            raise DemoFileError(
                f"{where}: cannot remove the interrupted write {name}, the file's HDF5 metadata is damaged "
                f"({' '.join(str(exc).split())})"
            ) from None
    _check_contiguous(ids, where)
    steps = sum(int(f[f"episode_{i}"].attrs["total_steps"]) for i in ids)
    f.attrs["total_episodes"] = len(ids)
    f.attrs["total_steps"] = steps
    return len(ids), steps


def _perturbation_mismatch(existing: DemoMetadata, new: DemoMetadata) -> str | None:
    """Why episodes of ``new``'s perturbation settings cannot be appended to a file of ``existing``'s, or None."""
    if existing.perturbation == new.perturbation:
        return None
    if existing.perturbation is None or new.perturbation is None:
        return "one holds perturbed driving (--perturb), the other does not"
    return f"its perturbation settings differ: {dict(existing.perturbation)} vs {dict(new.perturbation)}"


def _check_contiguous(ids: list[int], where: str) -> None:
    """Raise :class:`DemoFileError` unless ``ids`` (sorted) are ``0..N-1``."""
    if ids != list(range(len(ids))):
        missing = next(i for i in range(len(ids) + 1) if i not in ids)
        raise DemoFileError(f"{where}: episode ids are not contiguous (episode_{missing} is missing)")


def _json_text(value: Mapping[str, Any]) -> str:
    try:
        return json.dumps(value, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise DemoFileError(f"begin_episode: map_spec is not JSON-serialisable ({exc})") from None


__all__ = ["DemoWriter"]
