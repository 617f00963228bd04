"""Demo files as training data: checked against the vehicle's env, split by episode."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from demo_rl.data.reader import DemoFile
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


def load_demo_arrays(paths: Sequence[str | Path], vehicle: str) -> tuple[np.ndarray, np.ndarray]:
    """All (observation, action) pairs of the demo files (for the BC regulariser of fine-tuning)."""
    demos = load_checked(paths, vehicle)
    trajs = demos.to_trajectories()
    obs = np.concatenate([t.obs[:-1] for t in trajs]).astype(np.float32)
    acts = np.concatenate([t.acts for t in trajs]).astype(np.float32)
    return obs, acts
