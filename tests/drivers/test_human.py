"""The human model (:mod:`demo_rl.drivers.human`) on real physics: determinism, keyboard actions, and each
imperfection measured in its actions (reaction delay, key holds, cruise speed, late braking); its config, and the
``demos generate`` / ``evaluate`` commands that use it.

Episodes are short (small or easy maps, a few simulated seconds, map C for the holds and the speeds).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from demo_rl.cli.app import main
from demo_rl.config import from_dict
from demo_rl.data import load_demos, read_metadata, validate
from demo_rl.drivers import DRIVER_NAMES, CarDriverConfig, HumanModelConfig, HumanModelDriver, make_driver
from demo_rl.drivers.human import episode_entropy
from demo_rl.envs.registration import ENV_IDS, register_envs
from demo_rl.errors import ConfigError
from demo_rl.keymap import keys_from_state_vector, keys_to_action
from demo_rl.maps.builtin import builtin_map
from demo_rl.maps.generator import generate_map
from demo_rl.maps.io import save_map
from demo_rl.maps.model import MazeMap

VEHICLES = ("car", "drone")
PLAIN = {"reaction_delay_s": 0.0, "min_hold_s": 0.0, "throttle_hold_s": 0.0, "late_brake_prob": 0.0}
"""Settings that switch every imperfection off except the cruise factor."""


def _env(vehicle: str, m: MazeMap | str) -> gym.Env[Any, Any]:
    register_envs()
    return gym.make(ENV_IDS[vehicle], map=m)


def _drive(driver: Any, env: gym.Env[Any, Any], seed: int, limit: int = 2000) -> tuple[np.ndarray, np.ndarray, dict]:
    """Actions ``(T, 2)``, speeds ``(T,)`` (after each step) and the last info of one episode."""
    obs, info = env.reset(seed=seed)
    driver.reset(env)
    actions, speeds = [], []
    for _ in range(limit):
        a = driver.act(obs, env)
        actions.append(np.asarray(a).copy())
        obs, _, terminated, truncated, info = env.step(a)
        speeds.append(env.unwrapped.vehicle_state()["speed"])  # type: ignore[attr-defined]
        if terminated or truncated:
            break
    return np.array(actions), np.array(speeds), info


def _runs(levels: np.ndarray) -> list[int]:
    """Lengths of the runs of equal values, without the first and the last (cut by the episode's ends)."""
    change = np.flatnonzero(np.diff(levels) != 0) + 1
    bounds = np.concatenate([[0], change, [len(levels)]])
    return list(np.diff(bounds)[1:-1])


def _first_key(actions: np.ndarray) -> int:
    return int(np.flatnonzero(np.any(actions != 0, axis=1))[0])


# ----------------------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_same_seed_same_episode_in_any_order(vehicle: str) -> None:
    m = generate_map(31, 0.3, vehicle)
    env = _env(vehicle, m)
    cfg = HumanModelConfig(late_brake_prob=0.5)
    first, _, info = _drive(HumanModelDriver(vehicle, cfg), env, seed=5)
    reused = HumanModelDriver(vehicle, cfg)
    other, _, _ = _drive(reused, env, seed=6)  # another episode first: the draws follow the episode, not the order
    again, _, _ = _drive(reused, env, seed=5)
    np.testing.assert_array_equal(first, again)
    assert first.dtype == np.float32 and set(np.unique(first)) <= {-1.0, 0.0, 1.0}
    assert set(np.unique(other)) <= {-1.0, 0.0, 1.0}
    assert info["success"]


def test_the_episode_seeds_the_draws() -> None:
    env = _env("car", "C")
    env.reset(seed=1)
    a = episode_entropy(env)
    env.reset(seed=2)
    b = episode_entropy(env)
    env.reset(seed=1)
    assert episode_entropy(env) == a != b
    env.reset(seed=1, options={"map": builtin_map("A")})
    assert episode_entropy(env) != a  # the map counts too

    draws = []
    for seed in (0, 1):
        d = HumanModelDriver("car", HumanModelConfig(seed=seed))
        d.reset(env)
        draws.append(d.rng.random(4))
    assert not np.array_equal(*draws)


def test_different_seeds_give_different_episodes() -> None:
    env = _env("car", "A")
    runs = [
        _drive(HumanModelDriver("car", HumanModelConfig(seed=s, late_brake_prob=0.5)), env, seed=0)[0] for s in (0, 1)
    ]
    assert len(runs[0]) != len(runs[1]) or not np.array_equal(runs[0], runs[1])


# ------------------------------------------------------------------------------------ the imperfections
class _StepCommand:
    """Stands in for the heuristic: no command until ``at``, then full throttle (car) or +x (drone)."""

    def __init__(self, at: int) -> None:
        self.at, self.t = at, 0

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        self.t += 1
        return np.array([1.0, 0.0] if self.t > self.at else [0.0, 0.0], dtype=np.float32)


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("delay", [0.0, 0.25, 0.5])
def test_a_step_in_the_command_is_pressed_a_reaction_time_later(vehicle: str, delay: float, wall_map: MazeMap) -> None:
    env = _env(vehicle, wall_map)
    d = HumanModelDriver(vehicle, HumanModelConfig(reaction_delay_s=delay))
    obs, _ = env.reset(seed=0)
    d.reset(env)
    d.inner = _StepCommand(at=10)  # type: ignore[assignment]
    keys = []
    for _ in range(30):
        a = d.act(obs, env)
        keys.append(a)
        obs, *_ = env.step(a)
    assert _first_key(np.array(keys)) == 10 + round(delay / 0.05)
    assert keys[-1].tolist() == [1.0, 0.0]


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_first_response_lags_the_quantised_driver_by_the_delay(vehicle: str, wall_map: MazeMap) -> None:
    env = _env(vehicle, wall_map)
    plain, _, _ = _drive(make_driver("heuristic", vehicle, env, quantise=True), env, seed=0, limit=40)
    human, _, _ = _drive(make_driver("human-model", vehicle, env), env, seed=0, limit=40)
    assert _first_key(human) == _first_key(plain) + 5  # 0.25 s at 20 Hz


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_keys_are_held_at_least_the_hold_time(vehicle: str) -> None:
    env = _env(vehicle, "C")
    plain, _, _ = _drive(make_driver("heuristic", vehicle, env, quantise=True), env, seed=0)
    human, _, info = _drive(make_driver("human-model", vehicle, env), env, seed=0)
    assert info["success"]
    steering = (1,) if vehicle == "car" else (0, 1)
    for axis in steering:
        assert min(_runs(plain[:, axis])) == 1  # the plain quantiser dithers at the control rate
        runs = _runs(human[:, axis])
        assert len(runs) > 10 and min(runs) >= 3  # min_hold_s = 0.15 s
    if vehicle == "car":
        assert min(_runs(human[:, 0])) >= 2  # throttle_hold_s = 0.1 s


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_cruise_factor_scales_the_speeds(vehicle: str) -> None:
    env = _env(vehicle, "C")
    _, full_speed, full_info = _drive(HumanModelDriver(vehicle, HumanModelConfig(cruise_factor=1.0, **PLAIN)), env, 0)
    driver = HumanModelDriver(vehicle, HumanModelConfig(cruise_factor=0.8, **PLAIN))
    _, slow_speed, slow_info = _drive(driver, env, 0)
    assert full_info["success"] and slow_info["success"]
    mean = slow_speed.mean() / full_speed.mean()
    top = slow_speed.max() / full_speed.max()
    assert 0.78 < top < 0.88 and 0.78 < mean < 0.9, (mean, top)  # the accelerations from slow corners are not scaled
    assert float(driver.inner.path.speed.max()) <= 0.8 * 19.0 + 1e-9  # type: ignore[union-attr]


def test_late_braking_presses_the_brake_late(wall_map: MazeMap) -> None:
    env = _env("car", "A")
    on_time = HumanModelDriver("car", HumanModelConfig(late_brake_prob=0.0))
    late = HumanModelDriver("car", HumanModelConfig(late_brake_prob=1.0, late_brake_s=0.4))
    a0, _, _ = _drive(on_time, env, seed=0)
    a1, _, _ = _drive(late, env, seed=0)
    assert late.braking_events > 0 and late.late_brakes == late.braking_events and on_time.late_brakes == 0
    n = min(len(a0), len(a1))
    k = int(np.flatnonzero(np.any(a0[:n] != a1[:n], axis=1))[0])  # identical until the first braking event
    assert -1.0 in a0[k : k + 3, 0]
    assert -1.0 not in a1[k : k + 6, 0]  # 0.4 s (8 steps) from the event on: no brake
    assert -1.0 in a1[k + 6 : k + 12, 0]  # then it brakes


# ----------------------------------------------------------------------------------------------- config
def test_config_rejects_unknown_keys_and_bad_values(wall_map: MazeMap) -> None:
    assert "human-model" in DRIVER_NAMES
    with pytest.raises(ConfigError, match="unknown key 'reaction_delay'"):
        from_dict(HumanModelConfig, {"reaction_delay": 0.3})
    assert from_dict(HumanModelConfig, {"cruise_factor": 0.9}).cruise_factor == 0.9
    for bad in ({"cruise_factor": 0.0}, {"late_brake_prob": 1.5}, {"reaction_delay_s": -0.1}, {"seed": -1}):
        with pytest.raises(ConfigError, match="human model"):
            HumanModelConfig(**bad)
    env = _env("car", wall_map)
    with pytest.raises(ConfigError, match="HumanModelConfig"):
        make_driver("human-model", "car", env, config=CarDriverConfig())
    with pytest.raises(ConfigError, match="a drone env"):
        make_driver("human-model", "car", _env("drone", wall_map))
    from demo_rl.agents import agent_label, load_agent
    from demo_rl.pretrain.config import DAggerConfig

    assert isinstance(load_agent("human-model", "car", env), HumanModelDriver)
    assert agent_label("human-model") == "human-model"
    with pytest.raises(ConfigError, match="never quantised"):
        DAggerConfig(expert="human-model")


# ---------------------------------------------------------------------------------------------------- CLI
def test_cli_generate_and_evaluate(tmp_path: Path, wall_map: MazeMap, capsys: pytest.CaptureFixture[str]) -> None:
    settings = tmp_path / "human.yaml"
    settings.write_text("cruise_factor: 0.9\nseed: 3\n")
    out = tmp_path / "human.h5"
    args = ["demos", "generate", "--driver", "human-model", "--vehicle", "car", "--episodes", "2"]
    args += ["--difficulty", "0.1", "--seed", "40", "--no-progress", "--out", str(out)]
    assert main([*args, "--driver-config", str(settings)]) == 0
    assert capsys.readouterr().out.startswith("wrote 2 episodes (")
    demos = validate(out)
    assert demos.num_episodes == 2
    for ep in demos.episodes:
        assert ep.driver == "human-model" and ep.participant == "human-model" and ep.success
        assert set(np.unique(ep.actions)) <= {-1.0, 0.0, 1.0}
        assert ep.key_states is not None
        for action, keys in zip(ep.actions, ep.key_states, strict=True):
            np.testing.assert_array_equal(keys_to_action(keys_from_state_vector(keys), "car"), action)
    description = read_metadata(out).description
    params = json.loads(description.split("Human-model parameters (HumanModelConfig): ")[1].split("}")[0] + "}")
    assert params == {**asdict(HumanModelConfig()), "cruise_factor": 0.9, "seed": 3}

    # Appending with other settings is refused; with the same, the file grows.
    assert main([*args, "--append", "--episodes", "1"]) == 1
    assert "cannot append" in capsys.readouterr().err
    assert main([*args, "--append", "--episodes", "1", "--driver-config", str(settings)]) == 0
    assert load_demos(out).num_episodes == 3
    capsys.readouterr()

    settings.write_text("cruise: 0.9\n")
    assert main([*args[:-1], str(tmp_path / "bad.h5"), "--driver-config", str(settings)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: {settings}: unknown key 'cruise'") and err.count("\n") == 1
    assert not (tmp_path / "bad.h5").exists()

    wall = save_map(wall_map, tmp_path / "wall.json")
    rc = main(
        [
            "evaluate",
            "--agent",
            "human-model",
            "--compare",
            "heuristic",
            "--maps",
            str(wall),
            "--quiet",
            "--no-reference",
        ]
    )
    assert rc == 0
    table = capsys.readouterr().out
    assert "human-model" in table and "heuristic" in table and "wall" in table
