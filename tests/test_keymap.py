"""Tests of held keys → action mapping and key-state vectors."""

from __future__ import annotations

import numpy as np
import pytest

from demo_rl.errors import ConfigError
from demo_rl.keymap import (
    DRIVE_CODES,
    KEY_NAMES,
    SHORTCUTS,
    car_action,
    drone_action,
    key_state_vector,
    keys_from_state_vector,
    keys_to_action,
)


@pytest.mark.parametrize(
    ("keys", "expected"),
    [
        (set(), [0, 0]),
        ({"KeyW"}, [1, 0]),
        ({"ArrowUp"}, [1, 0]),
        ({"KeyW", "ArrowUp"}, [1, 0]),
        ({"KeyS"}, [-1, 0]),
        ({"ArrowDown"}, [-1, 0]),
        ({"KeyW", "KeyS"}, [0, 0]),
        ({"KeyA"}, [0, -1]),
        ({"ArrowRight"}, [0, 1]),
        ({"KeyA", "KeyD"}, [0, 0]),
        ({"KeyW", "KeyD"}, [1, 1]),
        ({"ArrowDown", "ArrowLeft"}, [-1, -1]),
        ({"KeyW", "ArrowUp", "KeyS", "KeyA", "ArrowLeft"}, [0, -1]),
        ({"KeyQ", "Space"}, [0, 0]),
    ],
)
def test_car_action(keys: set[str], expected: list[float]) -> None:
    action = car_action(keys)
    assert action.dtype == np.float32
    assert action.shape == (2,)
    np.testing.assert_array_equal(action, np.array(expected, dtype=np.float32))


@pytest.mark.parametrize(
    ("keys", "expected"),
    [
        (set(), [0, 0]),
        ({"KeyD"}, [1, 0]),
        ({"ArrowLeft"}, [-1, 0]),
        ({"KeyW"}, [0, 1]),
        ({"ArrowDown"}, [0, -1]),
        ({"KeyW", "KeyD"}, [1, 1]),
        ({"KeyS", "KeyA"}, [-1, -1]),
        ({"KeyW", "KeyS", "KeyA", "KeyD"}, [0, 0]),
    ],
)
def test_drone_action(keys: set[str], expected: list[float]) -> None:
    action = drone_action(keys)
    assert action.dtype == np.float32
    np.testing.assert_array_equal(action, np.array(expected, dtype=np.float32))


def test_actions_stay_in_box() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        keys = {k for k in KEY_NAMES if rng.random() < 0.5}
        for vehicle in ("car", "drone"):
            action = keys_to_action(keys, vehicle)
            assert np.all(np.abs(action) <= 1.0)


def test_keys_to_action_dispatch_and_unknown_vehicle() -> None:
    np.testing.assert_array_equal(keys_to_action({"KeyD"}, "car"), car_action({"KeyD"}))
    np.testing.assert_array_equal(keys_to_action({"KeyD"}, "drone"), drone_action({"KeyD"}))
    with pytest.raises(ConfigError, match="boat"):
        keys_to_action(set(), "boat")


def test_key_state_vector_round_trip() -> None:
    assert len(set(KEY_NAMES)) == len(KEY_NAMES) == 8
    vec = key_state_vector({"KeyW", "ArrowLeft", "KeyQ"})
    assert vec.dtype == np.uint8
    assert vec.shape == (len(KEY_NAMES),)
    assert vec.tolist() == [1, 0, 0, 0, 0, 0, 1, 0]
    assert keys_from_state_vector(vec) == {"KeyW", "ArrowLeft"}
    assert key_state_vector(()).sum() == 0
    with pytest.raises(ValueError, match="shape"):
        keys_from_state_vector(np.zeros(3))


def test_shortcuts_do_not_overlap_driving_keys() -> None:
    assert DRIVE_CODES.isdisjoint(SHORTCUTS)
    assert SHORTCUTS["KeyR"] == "toggle_recording"
    assert SHORTCUTS["Backspace"] == SHORTCUTS["KeyX"] == "discard_episode"
    assert SHORTCUTS["KeyN"] == "new_map"
    assert SHORTCUTS["KeyE"] == "end_episode"
