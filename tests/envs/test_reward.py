"""The reward (``MazeEnvConfig``: ``time_penalty``, ``progress_reward``, ``stall_penalty`` and the vehicle's crash
penalty): the terms sum to the reward, the path shaping telescopes, the same seed gives the same rewards, and the
removed reward options are refused unless a stored config holds their old defaults."""

from typing import Any

import numpy as np
import pytest

from demo_rl.config import from_dict
from demo_rl.drivers import make_driver
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.config import MazeEnvConfig
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.errors import ConfigError
from demo_rl.finetune.config import FinetuneConfig

K = 0.3


def _scripted(env: CarMazeEnv | DroneMazeEnv, seed: int) -> list[tuple[float, dict, Any, float]]:
    """An episode on a real map: the heuristic driver, with a stretch of full throttle and full steering (into a
    wall) after 3 s; per step the reward, info, the env's reward terms and the remaining planned path."""
    obs, _ = env.reset(seed=seed)
    driver = make_driver("heuristic", env.vehicle, env)
    driver.reset(env)
    out = []
    for t in range(3000):
        if 60 <= t < 110:
            action = np.array([1.0, 1.0]) if env.vehicle == "car" else np.array([0.0, 1.0])
        else:
            action = driver.act(obs, env)
        obs, r, te, tr, info = env.step(action)
        st = env.vehicle_state()
        out.append((r, info, env.reward_terms, env._remaining_path((st["x"], st["y"]))))
        if t == 110:
            driver.reset(env)  # the driver takes over again from where the stretch left the vehicle
        if te or tr:
            break
    return out


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_the_terms_sum_to_the_reward_and_the_shaping_telescopes(cls: type) -> None:
    env = cls(map="C", progress_reward=K)
    steps = _scripted(env, 0)
    info_end = steps[-1][1]
    assert info_end["success"] and info_end["collisions"] >= 1
    flat = {"car": 3.0, "drone": 0.1}[cls.vehicle]
    passed = crashes = 0
    for r, info, terms, _ in steps:
        new = info["collisions"] - crashes
        gained = info["checkpoints_passed"] - passed
        assert (terms.time, terms.crash, terms.checkpoints, terms.stall) == pytest.approx(
            (-0.1 * 0.05, -flat * new, gained, 0)
        )
        assert terms.total == pytest.approx(r, abs=1e-12)
        passed, crashes = info["checkpoints_passed"], info["collisions"]
    env.reset(seed=0)
    d_start = env._remaining
    # Σ (d_t − d_{t+1}) = d_0 − d_T, and d_T = 0 at the goal: the shaping pays k × the start's planned path.
    assert sum(x[2].shaping for x in steps) == pytest.approx(K * d_start, rel=1e-9)


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_the_same_seed_gives_the_same_rewards(cls: type) -> None:
    def rewards(seed: int) -> list[float]:
        env = cls(map=None, difficulty=1.0, progress_reward=K)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = []
        for _ in range(300):
            _, r, te, tr, _ = env.step(env.action_space.sample())
            out.append(r)
            if te or tr:
                env.reset()
        return out

    a, b, c = rewards(5), rewards(5), rewards(6)
    assert a == b and a != c


OLD_DEFAULTS = {"progress_potential": "path", "progress_discount": None, "crash_penalty_mode": "flat"}


def test_the_removed_reward_options_are_refused_unless_they_hold_their_old_defaults() -> None:
    plain = CarMazeEnv(map="C", progress_reward=K)
    old = CarMazeEnv(map="C", progress_reward=K, reward=OLD_DEFAULTS)  # a stored config from before the removal
    plain.reset(seed=1)
    old.reset(seed=1)
    for t in range(100):
        a = np.array([1.0, np.sin(t / 7)])
        assert plain.step(a)[1] == old.step(a)[1]
    for bad in ({"progress_potential": "geodesic"}, {"progress_discount": 0.997}, {"crash_speed_penalty": 0.3}):
        with pytest.raises(ConfigError, match=r"\.reward: the reward options .* were removed") as exc:
            CarMazeEnv(map="C", progress_reward=K, reward=bad)
        assert "\n" not in str(exc.value) and "docs/experiments.md" in str(exc.value)
        with pytest.raises(ConfigError, match=r"finetune\.yaml\.reward: the reward options"):
            from_dict(FinetuneConfig, {"reward": bad}, where="finetune.yaml")
    with pytest.raises(ConfigError, match="reward: the reward options"):
        from_dict(MazeEnvConfig, {"reward": {"progress_potential": "path", "shape": 1}})
    stored = from_dict(FinetuneConfig, {"reward": {**OLD_DEFAULTS, "crash_speed_penalty": 0.0}, "steps": 5})
    assert stored == FinetuneConfig(steps=5)
