"""Keyboard-like actions from any driver: -1/0/+1 per axis, with error diffusion so the average is right.

A human on a keyboard can only hold a key or not. :class:`QuantisedDriver` wraps a continuous driver and turns each
of its actions into the nearest keyboard action *after* adding the error it has accumulated so far (first-order
sigma-delta modulation, i.e. PWM/dithering over steps), so that over a few steps the applied actions average to
the continuous ones:

* car throttle: in units of force, because "down" brakes with 14.4 kN while moving forward but reverses with only
  4.8 kN from standstill, and "up" drives with 9.6 kN;
* car steering: in units of heading. A steering key held for one 50 ms step barely turns the car (the tyres build
  the yaw rate up at about 3 rad/s² and kill it again when the key is released), so dithering the command itself
  averages to far too little turning. Instead the yaw rate the continuous command asks for is compared, step by
  step, with the yaw rate a one-step model predicts for each key (rise 0.15 rad/s per step, decay 0.23, capped by
  the kinematic and the grip limit), and the key that keeps the accumulated heading error smallest is pressed;
* drone: as a 2-D vector over the nine key combinations, because the env scales a diagonal (±1, ±1) back to unit
  length.

Besides what the inner driver reads, the car's quantiser reads ``env.unwrapped.vehicle_state()`` (forward speed,
yaw rate) and ``vehicle_spec``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from demo_rl.geometry import FloatArray
from demo_rl.vehicles import CarSpec, vehicle_info

if TYPE_CHECKING:  # the protocol of the agents layer, for annotations only
    from demo_rl.agents.base import Agent as Driver

_LEVELS = np.array([-1.0, 0.0, 1.0])
_COMBOS = np.array([(x, y) for x in (-1.0, 0.0, 1.0) for y in (-1.0, 0.0, 1.0)])
_EFFECT = _COMBOS / np.maximum(1.0, np.linalg.norm(_COMBOS, axis=1, keepdims=True))
MAX_ERROR = 2.0
"""The accumulated error is clipped to this (in action units) so that a saturated stretch does not wind up."""
MAX_HEADING_ERROR = 0.15
"""The car's accumulated heading error is clipped to this (rad); the inner driver corrects the rest."""
YAW_RISE = 0.15
"""How much (rad/s) one step with a steering key held raises the car's yaw rate (measured)."""
YAW_DECAY = 0.23
"""How much (rad/s) the yaw rate falls in one step towards a smaller target (measured)."""
GRIP_ACCEL = 8.5
"""Lateral acceleration (m/s²) at which the tyres stop adding yaw rate (measured)."""


Allowed = tuple[tuple[float, ...] | None, tuple[float, ...] | None]
"""Per action axis, the levels (of -1, 0 and +1) it may take this step, or None: any."""


def _mask(allowed: tuple[float, ...] | None) -> np.ndarray:
    """Per entry of ``_LEVELS``, 0 if allowed, else infinity (a cost to add)."""
    if allowed is None:
        return np.zeros(len(_LEVELS))
    return np.where(np.isin(_LEVELS, allowed), 0.0, math.inf)


class QuantisedDriver:
    """Wraps ``inner`` and returns actions whose components are -1, 0 or +1.

    Args:
        inner: the continuous driver.
        vehicle: "car" or "drone".
    """

    def __init__(self, inner: Driver, vehicle: str) -> None:
        self.inner = inner
        self.vehicle = vehicle
        self.steered = vehicle_info(vehicle).steered
        self._error = np.zeros(2)
        self._heading_error = 0.0
        self._omega_wanted = 0.0
        self._omega = 0.0
        self._dt = 0.05

    def reset(self, env: gym.Env[Any, Any]) -> None:
        """Reset the inner driver and the accumulated error."""
        self.inner.reset(env)
        self._error = np.zeros(2)
        self._heading_error = 0.0
        self._omega_wanted = 0.0
        self._omega = 0.0
        self._dt = float(env.unwrapped.control_dt)  # type: ignore[attr-defined]

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        """The keyboard action closest to the inner action plus the accumulated error."""
        return self.quantise(np.asarray(self.inner.act(obs, env)), env)

    def quantise(self, action: np.ndarray, env: gym.Env[Any, Any], allowed: Allowed = (None, None)) -> np.ndarray:
        """The keyboard action for the continuous ``action`` (the inner driver's) on ``env`` now.

        Args:
            action: the continuous action.
            env: the env, in the state the action is for.
            allowed: per axis, the levels the key may take this step (one level: a held key), or None for any;
                each must allow at least one level. The key is the best allowed one and is accounted like any
                other: the error carries what it did not deliver (:class:`demo_rl.drivers.human.HumanModelDriver`
                holds keys this way).
        """
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if not self.steered:
            out = self._drone(a, allowed)
        else:
            u = env.unwrapped
            state = u.vehicle_state()  # type: ignore[attr-defined]
            self._omega = float(state["angular_velocity"])
            out = self._car(a, u.vehicle_spec, float(state["v_forward"]), allowed)  # type: ignore[attr-defined]
        return out.astype(np.float32)

    def _car(self, a: FloatArray, spec: CarSpec, v_forward: float, allowed: Allowed) -> FloatArray:
        # Throttle in units of the engine force, as the env applies it at this speed.
        down = spec.brake_force if v_forward > 0.3 else spec.reverse_force
        forces = np.array([-down, 0.0, spec.engine_force]) / spec.engine_force
        want = a[0] * (spec.engine_force if a[0] >= 0 else down) / spec.engine_force
        i = int(np.argmin(np.abs(want + self._error[0] - forces) + _mask(allowed[0])))
        self._error[0] = float(np.clip(self._error[0] + want - forces[i], -MAX_ERROR, MAX_ERROR))
        j = self._steer_key(a[1], spec, v_forward, allowed[1])
        return np.array([_LEVELS[i], _LEVELS[j]])

    def _steer_key(
        self, steer: float, spec: CarSpec, v_forward: float, allowed: tuple[float, ...] | None = None
    ) -> int:
        """Index into ``_LEVELS`` of the steering key (see the module docstring), one of the ``allowed`` levels."""
        omega = self._omega
        self._heading_error = float(
            np.clip(
                self._heading_error + (self._omega_wanted - omega) * self._dt, -MAX_HEADING_ERROR, MAX_HEADING_ERROR
            )
        )
        if abs(v_forward) < 0.3:
            self._omega_wanted = 0.0
            j = int(np.argmin(np.abs(steer + self._error[1] - _LEVELS) + _mask(allowed)))
            self._error[1] = float(np.clip(self._error[1] + steer - _LEVELS[j], -MAX_ERROR, MAX_ERROR))
            return j

        def rate(command: float) -> float:
            w = v_forward * math.tan(-command * spec.max_steer) / spec.wheelbase
            cap = GRIP_ACCEL / abs(v_forward)
            return float(np.clip(w, -cap, cap))

        wanted = rate(steer)
        best, best_err = 1, math.inf
        for j, q in enumerate(_LEVELS):
            if allowed is not None and q not in allowed:
                continue
            target = rate(q)
            step = YAW_RISE if abs(target) > abs(omega) and target * omega >= 0 else YAW_DECAY
            nxt = omega + float(np.clip(target - omega, -step, step))
            err = abs(self._heading_error + (wanted - nxt) * self._dt) + (0.0 if q == 0 else 1e-4)
            if err < best_err:
                best, best_err = j, err
        self._omega_wanted = wanted
        return best

    def _drone(self, a: FloatArray, allowed: Allowed) -> FloatArray:
        n = math.hypot(a[0], a[1])
        want = a / n if n > 1.0 else a
        cost = np.linalg.norm(want + self._error - _EFFECT, axis=1)
        for axis, levels in enumerate(allowed):
            if levels is not None:
                cost = cost + np.where(np.isin(_COMBOS[:, axis], levels), 0.0, math.inf)
        k = int(np.argmin(cost))
        err = self._error + want - _EFFECT[k]
        norm = float(np.hypot(*err))
        self._error = err * (MAX_ERROR / norm) if norm > MAX_ERROR else err
        return np.asarray(_COMBOS[k].copy())
