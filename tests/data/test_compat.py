"""check_compatible: demo metadata against a live env."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest

from demo_rl.data import DemoWriter, ObsField, check_compatible, load_demos
from demo_rl.data.schema import DemoMetadata
from demo_rl.data.testing import LAYOUT
from demo_rl.errors import DemoFileError


def _env(
    env_id: str = "demo_rl/CarMaze-v0", obs_dim: int = 22, act_high: float = 1.0, layout: object = LAYOUT
) -> SimpleNamespace:
    return SimpleNamespace(
        spec=SimpleNamespace(id=env_id),
        observation_space=gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32),
        action_space=gymnasium.spaces.Box(-act_high, act_high, (2,), np.float32),
        unwrapped=SimpleNamespace(observation_layout=layout),
    )


def test_compatible(meta: DemoMetadata) -> None:
    check_compatible(meta, _env())
    # the env's own field objects (not demo_rl.data.ObsField) are accepted
    env_fields = [SimpleNamespace(**f.__dict__) for f in LAYOUT]
    check_compatible(meta, _env(layout=env_fields))
    check_compatible(meta, _env(layout=None))  # an env without a layout: not compared


@pytest.mark.parametrize(
    ("env", "message"),
    [
        (
            _env(env_id="demo_rl/CarMaze-v1"),
            "env id mismatch: the demos were recorded in 'demo_rl/CarMaze-v0', the env is 'demo_rl/CarMaze-v1'",
        ),
        (
            _env(obs_dim=24),
            "observation space mismatch: demos have Box(shape=(22,), dtype=float32, [-inf, inf]), "
            "the env has Box(shape=(24,), dtype=float32, [-inf, inf])",
        ),
        (
            _env(act_high=2.0),
            "action space mismatch: demos have Box(shape=(2,), dtype=float32, [-1, 1]), "
            "the env has Box(shape=(2,), dtype=float32, [-2, 2])",
        ),
        (
            _env(layout=(*LAYOUT[:3], ObsField("goal", 20, 22))),
            "observation layout mismatch (demos vs env): "
            "observation layout differs at field 3 ('progress'): name 'progress' vs 'goal'",
        ),
    ],
)
def test_mismatch_is_one_line(meta: DemoMetadata, env: SimpleNamespace, message: str) -> None:
    with pytest.raises(DemoFileError) as exc:
        check_compatible(meta, env)
    assert str(exc.value) == message


def test_observation_layout_argument_overrides_env(meta: DemoMetadata) -> None:
    with pytest.raises(DemoFileError, match="2 fields"):
        check_compatible(
            meta,
            _env(),
            observation_layout=[{"name": "a", "start": 0, "stop": 11}, {"name": "b", "start": 11, "stop": 22}],
        )


def test_real_car_env_round_trip(tmp_path: Path) -> None:
    """Metadata taken from the car env itself; demos recorded in it are compatible with it."""
    try:
        env = gymnasium.make("demo_rl/CarMaze-v0", map="A")
    except Exception as exc:  # the env package is developed concurrently
        pytest.skip(f"car env unavailable: {exc}")
    meta = DemoMetadata.for_env(env, key_names=("up", "down", "left", "right"))
    assert meta.control_rate_hz > 0 and meta.observation_layout and meta.env_config == {"map": "A"}
    path = tmp_path / "car.h5"
    obs, _ = env.reset(seed=3)
    with DemoWriter(path, meta) as w:
        w.begin_episode(obs, map_spec="A", seed=3, driver="random")
        for _ in range(5):
            action = env.action_space.sample()
            obs, reward, terminated, truncated, _ = env.step(action)
            w.add_step(action, obs, reward, terminated, truncated, keys=[1, 0, 0, 0])
        w.end_episode(success=False)
    demos = load_demos(path)
    check_compatible(demos.metadata, env)
    assert demos.num_steps == 5
