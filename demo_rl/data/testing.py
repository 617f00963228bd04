"""Synthetic demo files for tests (shipped in the package, like ``imitation.testing``, so other stages' tests
can make demo files without an env).

The synthetic env looks like the car env from the outside: ``Box(-inf, inf, (22,))`` observations, ``Box(-1,
1, (2,))`` actions, four arrow keys, 20 Hz. The data are random but deterministic given the seed.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np

from demo_rl.data.schema import DemoMetadata, ObsField
from demo_rl.data.writer import DemoWriter

SYNTHETIC_ENV_ID = "demo_rl/CarMaze-v0"
OBS_DIM = 22
KEY_NAMES = ("up", "down", "left", "right")
LAYOUT = (
    ObsField("lidar", 0, 16, 10.0, "distances along 16 rays (m), divided by the max range"),
    ObsField("velocity", 16, 18, 5.0, "body-frame velocity (m/s)"),
    ObsField("heading", 18, 20, 1.0, "cos and sin of the heading to the next checkpoint"),
    ObsField("progress", 20, 22, 1.0, "distance to the next checkpoint and path progress"),
)


def synthetic_metadata(
    *,
    env_id: str = SYNTHETIC_ENV_ID,
    obs_dim: int = OBS_DIM,
    key_names: tuple[str, ...] = KEY_NAMES,
    info_keys: tuple[str, ...] = (),
    control_rate_hz: float = 20.0,
) -> DemoMetadata:
    """Return the metadata of a car-like synthetic env (see the module docstring)."""
    layout = LAYOUT if obs_dim == OBS_DIM else (ObsField("all", 0, obs_dim),)
    return DemoMetadata(
        env_id=env_id,
        observation_space=gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32),
        action_space=gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32),
        observation_layout=layout,
        control_rate_hz=control_rate_hz,
        env_config={"map": "A", "lidar_rays": 16},
        key_names=key_names,
        info_keys=info_keys,
        description="synthetic test data",
    )


def write_episode(
    writer: DemoWriter,
    rng: np.random.Generator,
    *,
    steps: int,
    driver: str = "human",
    participant: str = "tester",
    map_spec: str = "A",
    success: bool = True,
    with_keys: bool = True,
) -> None:
    """Record one random episode of ``steps`` steps (terminated at the end iff ``success``)."""
    meta = writer.metadata
    dim = meta.observation_space.shape[0]
    info_keys = meta.info_keys
    writer.begin_episode(
        rng.normal(size=dim),
        map_spec=map_spec,
        driver=driver,
        participant=participant,
        seed=int(rng.integers(0, 2**31)),
        difficulty=float(rng.integers(1, 6)),
        info={k: 0.0 for k in info_keys} if info_keys else None,
    )
    for t in range(steps):
        keys = rng.integers(0, 2, size=len(meta.key_names))
        if len(keys) == 4:  # up/down → throttle, left/right → steering, as the keyboard mapping does
            action = np.array([keys[0] - keys[1], keys[3] - keys[2]], dtype=np.float32)
        else:
            action = rng.uniform(-1, 1, size=2).astype(np.float32)
        last = t == steps - 1
        writer.add_step(
            action,
            rng.normal(size=dim),
            float(rng.normal()),
            terminated=last and success,
            truncated=last and not success,
            keys=keys if (with_keys and meta.key_names) else None,
            info={k: float(t + 1) for k in info_keys} if info_keys else None,
        )
    writer.end_episode(success=success)


def write_synthetic_demos(
    path: str | Path,
    *,
    episodes: int = 3,
    steps: int = 10,
    seed: int = 0,
    metadata: DemoMetadata | None = None,
) -> Path:
    """Write (or append) ``episodes`` random episodes of ``steps`` steps each to ``path`` and return it."""
    rng = np.random.default_rng(seed)
    with DemoWriter(path, metadata or synthetic_metadata()) as w:
        for i in range(episodes):
            write_episode(w, rng, steps=steps, success=i % 3 != 2, participant=f"p{i % 2}")
    return Path(path)


__all__ = [
    "KEY_NAMES",
    "LAYOUT",
    "OBS_DIM",
    "SYNTHETIC_ENV_ID",
    "synthetic_metadata",
    "write_episode",
    "write_synthetic_demos",
]
