"""Demo files as training data: checked against the vehicle's env, split by episode."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.data.reader import DemoFile
from demo_rl.envs.config import STANDSTILL_SCALE
from demo_rl.errors import DemoFileError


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


def zero_lidar(obs: np.ndarray, layout: Sequence[Any]) -> np.ndarray:
    """``obs`` (rows of observations of ``layout``) with the lidar slots zeroed in place, as the env does with
    ``lidar=False``."""
    for f in layout:
        if f.name == "lidar":
            obs[:, f.start : f.stop] = 0.0
    return obs


def without_lidar(traj: Any, layout: Sequence[Any]) -> Any:
    """An imitation ``Trajectory`` with its lidar slots zeroed (as the env does with ``lidar=False``); ``layout``
    is the demo file's observation layout."""
    return dataclasses.replace(traj, obs=zero_lidar(np.array(traj.obs, copy=True), layout))


def with_previous_action(traj: Any) -> Any:
    """An imitation ``Trajectory`` whose observations are each followed by the action before them (zeros at the
    first step), as the env observes with ``previous_action=True``."""
    acts = np.clip(np.asarray(traj.acts, dtype=np.float32), -1.0, 1.0)
    prev = np.concatenate([np.zeros((1, acts.shape[1]), dtype=np.float32), acts])
    obs = np.concatenate([np.asarray(traj.obs, dtype=np.float32), prev], axis=1)
    return dataclasses.replace(traj, obs=obs)


def standstill_column(
    obs: np.ndarray, layout: Sequence[Any], hold: float = 0.0, scale: float = STANDSTILL_SCALE
) -> np.ndarray:
    """The ``(T, 1)`` standstill times of an episode's consecutive observations ``obs`` (``layout`` names their
    velocity slots), as the env counts them with ``standstill_time=True`` and the clock's ``hold`` and ``scale``
    (``MazeEnvConfig.standstill_hold``, ``standstill_scale``): 0 at the first, then counted on."""
    from demo_rl.envs.config import CONTROL_DT, StandstillClock

    velocity = next(f for f in layout if f.name == "velocity")
    out = np.empty((len(obs), 1), dtype=np.float32)
    clock = StandstillClock(CONTROL_DT, hold, scale)
    for t, row in enumerate(np.asarray(obs, dtype=np.float32)):
        if t:
            clock.advance(row[velocity.start : velocity.stop])
        out[t, 0] = clock.value
    return out


def with_memory(
    traj: Any,
    layout: Sequence[Any],
    previous_action: bool,
    standstill_time: bool,
    standstill_hold: float = 0.0,
    standstill_scale: float = STANDSTILL_SCALE,
) -> Any:
    """An imitation ``Trajectory`` with the memory slots the env appends with ``previous_action`` and
    ``standstill_time`` (in the env's order, the clock with ``standstill_hold`` and ``standstill_scale``);
    ``layout`` is the recorded observations' layout."""
    out = traj
    if previous_action:
        out = with_previous_action(out)
    if standstill_time:
        column = standstill_column(np.asarray(traj.obs), layout, standstill_hold, standstill_scale)
        out = dataclasses.replace(out, obs=np.concatenate([np.asarray(out.obs, dtype=np.float32), column], axis=1))
    return out


def load_labelled_pairs(
    path: str | Path, vehicle: str, previous_action: bool = False, standstill_time: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The (observation, expert action) pairs of a DAgger run's ``dagger_data.npz``, checked against the env
    (with ``previous_action`` and ``standstill_time`` in its observation if asked)."""
    from demo_rl.finetune.vec import env_class

    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as f:
            obs, acts = np.asarray(f["obs"], dtype=np.float32), np.asarray(f["acts"], dtype=np.float32)
    except (OSError, ValueError, KeyError) as e:
        raise DemoFileError(f"{p}: not a DAgger data file with 'obs' and 'acts' arrays ({e})") from None
    env = env_class(vehicle)(map="C", previous_action=previous_action, standstill_time=standstill_time)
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
    previous_action: bool = False,
    lidar: bool = True,
    standstill_time: bool = False,
    standstill_hold: float = 0.0,
    standstill_scale: float = STANDSTILL_SCALE,
) -> tuple[np.ndarray, np.ndarray]:
    """All (observation, action) pairs of the demo files (for the BC regulariser of fine-tuning).

    HDF5 demo files give their recorded pairs (with ``previous_action``, each observation gets the episode's
    previous action appended, with ``standstill_time`` its standstill time, as the env counts it with
    ``standstill_hold`` and ``standstill_scale``); a DAgger
    run's ``dagger_data.npz`` gives the states it visited labelled with its expert's actions (their observations
    must already be of that layout). With ``lidar=False`` the lidar slots of every pair are zeroed, as the env
    does with that setting, so that the regulariser sees what the policy sees.
    """
    hdf5 = [p for p in paths if Path(p).suffix != ".npz"]
    parts: list[tuple[np.ndarray, np.ndarray]] = [
        load_labelled_pairs(p, vehicle, previous_action, standstill_time) for p in paths if Path(p).suffix == ".npz"
    ]
    if hdf5 or not parts:
        from demo_rl.pretrain.bc import flatten_trajectories

        demos = load_checked(hdf5, vehicle)
        layout = demos.metadata.observation_layout
        clock = (standstill_hold, standstill_scale)
        trajs = [with_memory(t, layout, previous_action, standstill_time, *clock) for t in demos.to_trajectories()]
        t_obs, t_acts = flatten_trajectories(trajs)
        parts.append((t_obs.numpy(), t_acts.numpy()))
    obs, acts = np.concatenate([o for o, _ in parts]), np.concatenate([a for _, a in parts])
    if not lidar:
        from demo_rl.finetune.vec import env_class

        env = env_class(vehicle)(map="C", previous_action=previous_action, standstill_time=standstill_time)
        zero_lidar(obs, env.observation_layout)
        env.close()
    return obs, acts
