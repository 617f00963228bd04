"""Held keyboard keys → vehicle action, key-state vectors, and recording shortcuts.

Keys are identified by their DOM ``KeyboardEvent.code`` (``"KeyW"``, ``"ArrowUp"``, ...), i.e. by physical
position, so WASD stays WASD on AZERTY or Dvorak layouts. Each logical direction has two keys (WASD and the
arrows); holding both keys of one direction counts once, holding opposite directions cancels to 0.

Car action, ``Box(-1, 1, (2,))``: ``[throttle, steering]`` with throttle ``+1`` for up (W/↑), ``-1`` for down
(S/↓, brake/reverse) and steering ``-1`` for left (A/←), ``+1`` for right (D/→).

Drone action, ``Box(-1, 1, (2,))``: ``[accel_x, accel_y]`` with right ``+x``, left ``-x``, up ``+y``, down
``-y`` (``y`` is the drone's second planar axis).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import numpy.typing as npt

from demo_rl.vehicles import vehicle_info

UP_KEYS = frozenset({"KeyW", "ArrowUp"})
DOWN_KEYS = frozenset({"KeyS", "ArrowDown"})
LEFT_KEYS = frozenset({"KeyA", "ArrowLeft"})
RIGHT_KEYS = frozenset({"KeyD", "ArrowRight"})

KEY_NAMES: tuple[str, ...] = (
    "KeyW",
    "KeyS",
    "KeyA",
    "KeyD",
    "ArrowUp",
    "ArrowDown",
    "ArrowLeft",
    "ArrowRight",
)
"""Fixed order of the driving keys in :func:`key_state_vector` (stored with every demo file)."""

DRIVE_CODES = frozenset(KEY_NAMES)
"""The ``KeyboardEvent.code`` values whose held state drives the vehicle."""

SHORTCUTS: Mapping[str, str] = {
    "KeyR": "toggle_recording",
    "Backspace": "discard_episode",
    "KeyX": "discard_episode",
    "KeyE": "end_episode",
    "KeyN": "new_map",
}
"""Non-driving keys forwarded from the page as one-shot events: ``code`` → command name."""


def _axis(keys: frozenset[str], positive: frozenset[str], negative: frozenset[str]) -> float:
    value = float(not keys.isdisjoint(positive)) - float(not keys.isdisjoint(negative))
    return float(np.clip(value, -1.0, 1.0))


def car_action(keys: Iterable[str]) -> npt.NDArray[np.float32]:
    """Map held keys to a car action.

    Args:
        keys: ``KeyboardEvent.code`` values currently held; unknown codes are ignored.

    Returns:
        ``float32`` array ``[throttle, steering]`` in ``[-1, 1]``.
    """
    held = frozenset(keys)
    throttle = _axis(held, UP_KEYS, DOWN_KEYS)
    steering = _axis(held, RIGHT_KEYS, LEFT_KEYS)
    return np.array([throttle, steering], dtype=np.float32)


def drone_action(keys: Iterable[str]) -> npt.NDArray[np.float32]:
    """Map held keys to a drone action.

    Args:
        keys: ``KeyboardEvent.code`` values currently held; unknown codes are ignored.

    Returns:
        ``float32`` array ``[accel_x, accel_y]`` in ``[-1, 1]``.
    """
    held = frozenset(keys)
    accel_x = _axis(held, RIGHT_KEYS, LEFT_KEYS)
    accel_y = _axis(held, UP_KEYS, DOWN_KEYS)
    return np.array([accel_x, accel_y], dtype=np.float32)


def keys_to_action(keys: Iterable[str], vehicle: str) -> npt.NDArray[np.float32]:
    """Map held keys to the action of ``vehicle``.

    Args:
        keys: ``KeyboardEvent.code`` values currently held.
        vehicle: a vehicle of :data:`demo_rl.vehicles.VEHICLE_TABLE`: a steered one drives as the car, the others
            as the drone.

    Returns:
        The ``float32`` action of shape ``(2,)``.

    Raises:
        ConfigError: If ``vehicle`` is unknown.
    """
    return car_action(keys) if vehicle_info(vehicle).steered else drone_action(keys)


def key_state_vector(keys: Iterable[str]) -> npt.NDArray[np.uint8]:
    """Encode held keys as one ``uint8`` (0/1) per key of :data:`KEY_NAMES`, for the demo file.

    Args:
        keys: ``KeyboardEvent.code`` values currently held; codes not in :data:`KEY_NAMES` are ignored.

    Returns:
        ``uint8`` array of shape ``(len(KEY_NAMES),)``.
    """
    held = frozenset(keys)
    return np.array([name in held for name in KEY_NAMES], dtype=np.uint8)


def keys_from_state_vector(state: npt.ArrayLike) -> frozenset[str]:
    """Decode a :func:`key_state_vector` back into the set of held key codes.

    Args:
        state: Array of shape ``(len(KEY_NAMES),)``; non-zero entries are held keys.

    Returns:
        The held key codes.

    Raises:
        ValueError: If ``state`` has the wrong shape.
    """
    arr = np.asarray(state)
    if arr.shape != (len(KEY_NAMES),):
        raise ValueError(f"key state vector must have shape ({len(KEY_NAMES)},), got {arr.shape}")
    return frozenset(name for name, on in zip(KEY_NAMES, arr, strict=True) if on)
