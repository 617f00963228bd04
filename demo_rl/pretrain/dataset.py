"""Demo files as training data: checked against the vehicle's env, split by episode."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.data.reader import DemoFile
from demo_rl.envs.config import STANDSTILL_SCALE, ObservationConfig
from demo_rl.errors import ConfigError, DemoFileError


def load_checked(paths: Sequence[str | Path], vehicle: str) -> DemoFile:
    """Load and concatenate demo files, checking them against the ``vehicle`` env (id, spaces, layout)."""
    import gymnasium as gym

    from demo_rl.data import check_compatible, load_many
    from demo_rl.envs.registration import ENV_IDS

    if not paths:
        raise DemoFileError("no demo files given")
    demos = load_many([Path(p) for p in paths])
    env = gym.make(ENV_IDS[vehicle])
    try:
        check_compatible(demos.metadata, env)
    finally:
        env.close()
    if demos.num_episodes == 0:
        raise DemoFileError(f"{paths[0]}: the demo files hold no episodes")
    return demos


def split_episodes(n: int, fraction: float, rng: np.random.Generator) -> tuple[list[int], list[int]]:
    """Shuffle episode indices and hold out ``fraction`` of them (at least one when n ≥ 2)."""
    order = rng.permutation(n).tolist()
    k = 0 if n < 2 else max(1, round(fraction * n))
    return sorted(order[k:]), sorted(order[:k])


MIN_BATCH_TRANSITIONS = 32
"""Fewest training transitions BC or GAIL trains on (1.6 s of driving at 20 Hz): below it a batch is refused."""


def fit_batch(n_transitions: int, batch_size: int, method: str) -> int:
    """The batch a method can draw from ``n_transitions`` demo transitions: ``batch_size``, or, when the demos
    hold fewer (a person records 5–10 episodes, not 40), the largest power of two that fits.

    imitation's data loaders drop the last incomplete batch, so a batch larger than the demos never yields one;
    a power of two ≤ the transitions draws a fresh shuffle of most of them each time.

    Args:
        n_transitions: transitions in the training episodes.
        batch_size: the configured batch (``bc.batch_size``, ``gail.demo_batch_size``).
        method: ``BC`` or ``GAIL``, for the error.

    Raises:
        ConfigError: fewer than :data:`MIN_BATCH_TRANSITIONS` transitions.
    """
    if n_transitions >= batch_size:
        return batch_size
    if n_transitions < MIN_BATCH_TRANSITIONS:
        raise ConfigError(
            f"{method} needs at least {MIN_BATCH_TRANSITIONS} demo transitions in the training episodes, they hold "
            f"{n_transitions}; record more or longer episodes"
        )
    return 1 << (n_transitions.bit_length() - 1)


def zero_lidar(obs: np.ndarray, layout: Sequence[Any]) -> np.ndarray:
    """``obs`` (rows of observations of ``layout``) with the lidar slots zeroed in place, as the env does
    without lidar (``observation.lidar`` false)."""
    for f in layout:
        if f.name == "lidar":
            obs[:, f.start : f.stop] = 0.0
    return obs


def without_lidar(traj: Any, layout: Sequence[Any]) -> Any:
    """An imitation ``Trajectory`` with its lidar slots zeroed (as the env does without lidar); ``layout``
    is the demo file's observation layout."""
    return dataclasses.replace(traj, obs=zero_lidar(np.array(traj.obs, copy=True), layout))


def standstill_column(
    obs: np.ndarray, layout: Sequence[Any], hold: float = 0.0, scale: float = STANDSTILL_SCALE
) -> np.ndarray:
    """The ``(T, 1)`` standstill times of an episode's consecutive observations ``obs`` (``layout`` names their
    velocity slots), as the env counts them with the standstill clock of ``hold`` and ``scale`` (``ObservationConfig``):
    0 at the first, then counted on."""
    from demo_rl.envs.config import CONTROL_DT, StandstillClock

    velocity = next(f for f in layout if f.name == "velocity")
    out = np.empty((len(obs), 1), dtype=np.float32)
    clock = StandstillClock(CONTROL_DT, hold, scale)
    for t, row in enumerate(np.asarray(obs, dtype=np.float32)):
        if t:
            clock.advance(row[velocity.start : velocity.stop])
        out[t, 0] = clock.value
    return out


def with_clock(traj: Any, layout: Sequence[Any], observation: ObservationConfig) -> Any:
    """An imitation ``Trajectory`` with the standstill clock appended to its observations if ``observation`` has
    it (as the env appends it); ``layout`` is the recorded observations' layout."""
    if not observation.standstill_time:
        return traj
    column = standstill_column(np.asarray(traj.obs), layout, observation.standstill_hold, observation.standstill_scale)
    return dataclasses.replace(traj, obs=np.concatenate([np.asarray(traj.obs, dtype=np.float32), column], axis=1))


def load_labelled_pairs(
    path: str | Path, vehicle: str, observation: ObservationConfig | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The (observation, expert action) pairs of a DAgger run's ``dagger_data.npz``, checked against the env of
    ``observation``."""
    from demo_rl.envs.registration import env_class

    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as f:
            obs, acts = np.asarray(f["obs"], dtype=np.float32), np.asarray(f["acts"], dtype=np.float32)
    except (OSError, ValueError, KeyError) as e:
        raise DemoFileError(f"{p}: not a DAgger data file with 'obs' and 'acts' arrays ({e})") from None
    env = env_class(vehicle)(map="C", observation=observation or ObservationConfig())
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]  # type: ignore[index]
    env.close()
    if obs.ndim != 2 or obs.shape[1] != n_obs or acts.shape != (len(obs), n_act):
        raise DemoFileError(
            f"{p}: holds observations {obs.shape} and actions {acts.shape}, the {vehicle} env has "
            f"({n_obs},) and ({n_act},)"
        )
    if not (np.isfinite(obs).all() and np.isfinite(acts).all()):
        raise DemoFileError(f"{p}: holds NaN or infinite values")
    return obs, acts


def load_demo_arrays(
    paths: Sequence[str | Path],
    vehicle: str,
    observation: ObservationConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """All (observation, action) pairs of the demo files (for the BC regulariser of fine-tuning), observed as
    ``observation`` says.

    HDF5 demo files give their recorded pairs (with the standstill clock, each observation gets its standstill
    time, as the env counts it); a DAgger run's ``dagger_data.npz`` gives the states it visited labelled with its
    expert's actions (their observations must already be of that layout). Without lidar the lidar slots of
    every pair are zeroed, as the env does, so that the regulariser sees what the policy sees.
    """
    obs_cfg = observation or ObservationConfig()
    hdf5 = [p for p in paths if Path(p).suffix != ".npz"]
    parts: list[tuple[np.ndarray, np.ndarray]] = [
        load_labelled_pairs(p, vehicle, obs_cfg) for p in paths if Path(p).suffix == ".npz"
    ]
    if hdf5 or not parts:
        from demo_rl.pretrain.bc import flatten_trajectories

        demos = load_checked(hdf5, vehicle)
        layout = demos.metadata.observation_layout
        trajs = [with_clock(t, layout, obs_cfg) for t in demos.to_trajectories()]
        t_obs, t_acts = flatten_trajectories(trajs)
        parts.append((t_obs.numpy(), t_acts.numpy()))
    obs, acts = np.concatenate([o for o, _ in parts]), np.concatenate([a for _, a in parts])
    if not obs_cfg.lidar:
        from demo_rl.envs.registration import env_class

        env = env_class(vehicle)(map="C", observation=obs_cfg)
        zero_lidar(obs, env.observation_layout)
        env.close()
    return obs, acts
