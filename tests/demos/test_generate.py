"""Scripted demos (`demo-rl demos generate`): format, quantisation and key states, seeds, retries, refusals.

Episodes are short (a few seconds of simulated driving); the suite drives about 25 of them. Failures are kept
(``only_success=False``) wherever success is not the point, so that the tests do not depend on how well the
drivers, which are still being tuned, drive.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from demo_rl.cli.app import main
from demo_rl.data import load_demos, read_metadata, validate
from demo_rl.demos.generate import (
    INFO_KEYS,
    MAX_DEMO_SEED,
    action_key_table,
    generate_demos,
    resolve_demo_map,
)
from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.keymap import KEY_NAMES, keys_from_state_vector, keys_to_action
from demo_rl.maps.builtin import builtin_map
from demo_rl.maps.generator import generate_map
from demo_rl.maps.io import map_from_json

EASY = 0.1


def _keyboard_consistent(path: Path, vehicle: str) -> None:
    """Every action is -1/0/+1 per axis and is exactly what the stored keys give through the recorder's keymap."""
    demos = load_demos(path)
    assert demos.metadata.key_names == KEY_NAMES
    for ep in demos.episodes:
        assert set(np.unique(ep.actions)) <= {-1.0, 0.0, 1.0}
        assert ep.key_states is not None and ep.key_states.shape == (ep.num_steps, len(KEY_NAMES))
        for action, keys in zip(ep.actions, ep.key_states, strict=True):
            np.testing.assert_array_equal(keys_to_action(keys_from_state_vector(keys), vehicle), action)


def test_map_c_quantised_car(tmp_path: Path) -> None:
    out = tmp_path / "c.h5"
    summary = generate_demos(out, vehicle="car", episodes=2, map_spec="C", quantise=True, only_success=False)
    assert summary.complete and summary.episodes == summary.attempts == 2 and summary.seeds == (0, 1)
    demos = validate(out)
    assert demos.num_episodes == 2 and demos.num_steps == summary.steps == summary.file_steps
    assert demos.metadata.env_id == "demo_rl/CarMaze-v0" and demos.metadata.env_config == {}
    for ep in demos.episodes:
        assert ep.map_spec == "C" and ep.difficulty is None
        assert ep.driver == "heuristic-quantised" and ep.participant == "heuristic"
    _keyboard_consistent(out, "car")


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_random_maps_quantised(tmp_path: Path, vehicle: str) -> None:
    out = tmp_path / f"{vehicle}.h5"
    summary = generate_demos(
        out, vehicle=vehicle, episodes=2, difficulty=EASY, seed=7, quantise=True, only_success=False
    )
    demos = validate(out)
    assert demos.num_episodes == 2 and summary.file_episodes == 2
    assert [ep.seed for ep in demos.episodes] == [7, 8]
    for ep in demos.episodes:
        assert ep.difficulty == pytest.approx(EASY)
        assert ep.seed is not None
        stored = map_from_json(ep.map_spec)  # the full map, replayable without the generator
        assert stored.to_json() == generate_map(ep.seed, EASY, vehicle).to_json()
    _keyboard_consistent(out, vehicle)


def test_unquantised_has_no_keys(tmp_path: Path) -> None:
    out = tmp_path / "cont.h5"
    generate_demos(out, vehicle="car", episodes=1, difficulty=EASY, only_success=False)
    demos = validate(out)
    assert demos.metadata.key_names == () and demos.metadata.info_keys == ()
    ep = demos.episodes[0]
    assert ep.key_states is None and ep.driver == "heuristic"
    assert not set(np.unique(ep.actions)) <= {-1.0, 0.0, 1.0}  # continuous


def test_same_seed_same_content(tmp_path: Path) -> None:
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    for out in (a, b):
        generate_demos(out, vehicle="car", episodes=2, difficulty=0.3, seed=3, quantise=True, only_success=False)
    da, db = load_demos(a), load_demos(b)
    for ea, eb in zip(da.episodes, db.episodes, strict=True):
        np.testing.assert_array_equal(ea.observations, eb.observations)
        np.testing.assert_array_equal(ea.actions, eb.actions)
        np.testing.assert_array_equal(ea.rewards, eb.rewards)
        assert ea.key_states is not None and eb.key_states is not None
        np.testing.assert_array_equal(ea.key_states, eb.key_states)
        assert (ea.map_spec, ea.seed, ea.success) == (eb.map_spec, eb.seed, eb.success)
    assert da.metadata.description == db.metadata.description


def test_key_table_inverts_the_recorder_keymap() -> None:
    def held(vehicle: str, action: tuple[float, float]) -> set[str]:
        return set(keys_from_state_vector(action_key_table(vehicle)[action]))

    assert held("car", (1.0, 0.0)) == {"ArrowUp"} and held("car", (-1.0, 0.0)) == {"ArrowDown"}
    assert held("car", (0.0, -1.0)) == {"ArrowLeft"} and held("car", (0.0, 1.0)) == {"ArrowRight"}
    assert held("car", (1.0, -1.0)) == {"ArrowUp", "ArrowLeft"} and held("car", (0.0, 0.0)) == set()
    assert held("drone", (1.0, 0.0)) == {"ArrowRight"} and held("drone", (-1.0, 0.0)) == {"ArrowLeft"}
    assert held("drone", (0.0, 1.0)) == {"ArrowUp"} and held("drone", (0.0, -1.0)) == {"ArrowDown"}
    for vehicle in ("car", "drone"):
        table = action_key_table(vehicle)
        assert len(table) == 9
        for action, keys in table.items():
            assert tuple(keys_to_action(keys_from_state_vector(keys), vehicle)) == action


def test_info_keys_are_the_recorders(tmp_path: Path) -> None:
    from demo_rl.record.session import INFO_KEYS as RECORDER_INFO_KEYS

    assert INFO_KEYS == RECORDER_INFO_KEYS
    out = tmp_path / "infos.h5"
    generate_demos(out, vehicle="drone", episodes=1, difficulty=EASY, quantise=True, infos=True, only_success=False)
    demos = validate(out)
    assert demos.metadata.info_keys == INFO_KEYS
    ep = demos.episodes[0]
    np.testing.assert_allclose(ep.infos["wall_time_s"], ep.infos["time_s"])
    assert ep.infos["time_s"][-1] == pytest.approx(ep.time_s)


class _FailFirst:
    """Stands still (never reaching the goal) in the first ``fail`` episodes, then drives like ``inner``."""

    def __init__(self, inner: Any, fail: int) -> None:
        self.inner, self.fail, self.episode = inner, fail, -1

    def reset(self, env: gym.Env[Any, Any]) -> None:
        self.episode += 1
        self.inner.reset(env)

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        if self.episode < self.fail:
            return np.zeros(2, dtype=np.float32)
        return np.asarray(self.inner.act(obs, env))


def _failing_driver(monkeypatch: pytest.MonkeyPatch, fail: int) -> None:
    import demo_rl.demos.generate

    real = demo_rl.demos.generate.scripted_driver
    monkeypatch.setattr(demo_rl.demos.generate, "scripted_driver", lambda *a, **k: _FailFirst(real(*a, **k), fail))


def test_failures_are_retried_with_the_next_seed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _failing_driver(monkeypatch, fail=1)
    out = tmp_path / "retry.h5"
    summary = generate_demos(out, vehicle="car", episodes=1, map_spec="C", seed=5, quantise=True)
    assert summary.complete and summary.attempts == 2 and summary.failures == 1 and summary.seeds == (5, 6)
    demos = validate(out)
    assert [(ep.seed, ep.success) for ep in demos.episodes] == [(6, True)]
    assert "Only successful episodes" in demos.metadata.description


def test_retries_are_capped_and_failures_can_be_kept(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _failing_driver(monkeypatch, fail=100)
    out = tmp_path / "fail.h5"
    summary = generate_demos(out, vehicle="car", episodes=3, map_spec="C", max_retries=2)
    assert not summary.complete and summary.episodes == 0 and summary.attempts == 2
    assert validate(out).num_episodes == 0

    kept = tmp_path / "kept.h5"
    summary = generate_demos(kept, vehicle="car", episodes=2, map_spec="C", only_success=False)
    assert summary.complete and summary.successes == 0 and summary.failures == 2
    demos = validate(kept)
    assert [ep.success for ep in demos.episodes] == [False, False]
    assert "Successful and failed episodes" in demos.metadata.description


def test_refuses_test_maps(tmp_path: Path) -> None:
    for name in ("D", "e"):
        with pytest.raises(ConfigError, match="test map"):
            generate_demos(tmp_path / "x.h5", vehicle="car", episodes=1, map_spec=name)
    copy = tmp_path / "my_map.json"
    d = builtin_map("D").to_dict()
    d["name"] = "renamed"
    copy.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match="geometry of test map D"):
        resolve_demo_map(copy)
    assert not (tmp_path / "x.h5").exists()
    assert resolve_demo_map("A").name == "A"


def test_refuses_bad_arguments(tmp_path: Path) -> None:
    out = tmp_path / "x.h5"
    with pytest.raises(ConfigError, match="random maps only"):
        generate_demos(out, vehicle="car", episodes=1, map_spec="C", difficulty=0.5)
    with pytest.raises(ConfigError, match="seed must be"):
        generate_demos(out, vehicle="car", episodes=1, seed=MAX_DEMO_SEED)
    with pytest.raises(ConfigError, match="unknown vehicle"):
        generate_demos(out, vehicle="boat", episodes=1)
    assert not out.exists()


def test_append_skips_used_seeds_and_checks_settings(tmp_path: Path) -> None:
    out = tmp_path / "a.h5"
    generate_demos(out, vehicle="car", episodes=1, difficulty=EASY, seed=0, quantise=True, only_success=False)
    with pytest.raises(DemoFileError, match="already exists"):
        generate_demos(out, vehicle="car", episodes=1, difficulty=EASY, quantise=True, only_success=False)
    summary = generate_demos(
        out, vehicle="car", episodes=1, difficulty=0.2, seed=0, quantise=True, only_success=False, append=True
    )
    assert summary.seeds == (1,) and summary.file_episodes == 2
    demos = validate(out)
    assert [(ep.seed, ep.difficulty) for ep in demos.episodes] == [(0, pytest.approx(EASY)), (1, pytest.approx(0.2))]
    with pytest.raises(DemoFileError, match="cannot append"):  # failures dropped vs kept: another description
        generate_demos(out, vehicle="car", episodes=1, difficulty=EASY, quantise=True, append=True)
    with pytest.raises(DemoFileError, match="cannot append"):
        generate_demos(
            out, vehicle="drone", episodes=1, difficulty=EASY, quantise=True, only_success=False, append=True
        )
    assert validate(out).num_episodes == 2


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli.h5"
    args = ["demos", "generate", "--driver", "heuristic", "--vehicle", "drone", "--episodes", "1"]
    args += ["--difficulty", str(EASY), "--seed", "11", "--quantise", "--keep-failures", "--no-progress"]
    assert main([*args, "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith("wrote 1 episode (")
    assert read_metadata(out).key_names == KEY_NAMES
    assert load_demos(out).episodes[0].seed == 11

    before = out.read_bytes()
    assert main([*args, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err == f"error: {out} already exists; use --append to add episodes to it, or choose another file\n"
    assert out.read_bytes() == before

    assert main(["demos", "generate", "--map", "D", "--out", str(tmp_path / "d.h5")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: map D is a test map") and err.count("\n") == 1
    assert not (tmp_path / "d.h5").exists()
