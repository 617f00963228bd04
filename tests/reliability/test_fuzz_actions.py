"""Fuzzing ``env.step`` of both envs (made with ``gym.make``, checker wrappers included) with random actions:
NaN, ±inf, huge and subnormal numbers, every numpy dtype (ints, bools, complex, strings, objects), wrong shapes
(scalars, empty, (3,), (2, 1), (1, 2), nested) and Python values (None, strings, dicts, huge integers).

Every step must either return a finite observation inside the observation space and a finite reward, or raise
:class:`~demo_rl.errors.InvalidAction` (the clean error); after an invalid action the env must go on stepping.
The envs validate actions in Python before the physics sees them, so these run in the pytest process.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from demo_rl.envs.registration import ENV_IDS, register_envs
from demo_rl.errors import InvalidAction
from tests.reliability.fuzzing import fuzz_settings
from tests.reliability.helpers import record_figures

SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 0.0, 1.0, -1.0, 1.0000001, 1e30]
floats = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True), st.floats(-2, 2))
shapes = st.one_of(
    st.just((2,)),
    st.just(()),
    st.just((0,)),
    st.just((1,)),
    st.just((3,)),
    st.just((1, 2)),
    st.just((2, 1)),
    st.just((2, 2)),
    hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=3),
)


def _cast(values: np.ndarray, dtype: Any) -> np.ndarray:
    """``values`` in a narrower float type: what does not fit becomes ±inf, as a caller's cast would."""
    with np.errstate(over="ignore"):
        return values.astype(dtype)


numeric_dtypes = st.sampled_from(
    [np.float16, np.float32, np.float64, np.longdouble, np.int8, np.int64, np.uint8, np.uint64, np.bool_]
)
numeric_arrays = st.one_of(
    st.tuples(hnp.arrays(np.float64, shapes, elements=floats), st.sampled_from([np.float16, np.float32])).map(
        lambda pair: _cast(*pair)
    ),
    hnp.arrays(np.float64, shapes, elements=floats),
    hnp.arrays(numeric_dtypes, shapes),
)
odd_arrays = st.one_of(
    hnp.arrays(st.sampled_from([np.complex64, np.complex128]), shapes),
    hnp.arrays(st.sampled_from(["U4", "S4"]), shapes),
    hnp.arrays(
        np.dtype(object),
        shapes,
        elements=st.one_of(st.none(), floats, st.text(max_size=3), st.integers(-(10**400), 10**400)),
    ),
    hnp.arrays(np.dtype("datetime64[s]"), shapes),
)
python_values = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        floats,
        st.integers(-(10**400), 10**400),
        st.text(max_size=4),
        st.binary(max_size=4),
        st.complex_numbers(allow_nan=True, allow_infinity=True),
    ),
    lambda children: st.one_of(
        st.lists(children, max_size=3), st.tuples(children, children), st.dictionaries(st.text(max_size=2), children)
    ),
    max_leaves=6,
)
actions = st.one_of(numeric_arrays, numeric_arrays, odd_arrays, python_values)


@pytest.fixture(scope="module", params=["car", "drone"])
def env(request: pytest.FixtureRequest) -> Iterator[gym.Env[Any, Any]]:
    register_envs()
    e = gym.make(ENV_IDS[request.param], map="C")
    e.reset(seed=0)
    yield e
    e.close()


def _step(env: gym.Env[Any, Any], action: Any, outcomes: dict[str, int]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's warnings about odd actions are not failures
        try:
            obs, reward, terminated, truncated, _ = env.step(action)
        except InvalidAction as exc:
            assert "\n" not in str(exc)
            outcomes["invalid"] = outcomes.get("invalid", 0) + 1
            obs, reward, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))  # it still steps
        else:
            outcomes["stepped"] = outcomes.get("stepped", 0) + 1
    space = env.observation_space
    assert np.all(np.isfinite(obs)) and space.contains(np.asarray(obs, dtype=space.dtype)), obs
    assert math.isfinite(reward)
    if terminated or truncated:
        env.reset()


def _run(env: gym.Env[Any, Any], examples: int, slow: bool) -> dict[str, int]:
    outcomes: dict[str, int] = {}
    tried = [0]

    @fuzz_settings(examples, slow=slow)
    @given(action=actions)
    def fuzz(action: Any) -> None:
        tried[0] += 1
        _step(env, action, outcomes)

    fuzz()
    vehicle = env.unwrapped.vehicle  # type: ignore[attr-defined]
    record_figures(f"fuzz_actions[{vehicle},{'slow' if slow else 'default'}]", actions=tried[0], outcomes=outcomes)
    return outcomes


# Inputs that found bugs: always tried.
REGRESSIONS: list[Any] = [10**400, [10**400, 0], np.array([1 + 2j, 0]), ["1", "0"], [[1.0, 0.0]], np.float64("nan")]


def test_fuzz_env_step(env: gym.Env[Any, Any]) -> None:
    outcomes: dict[str, int] = {}
    for action in REGRESSIONS:
        _step(env, action, outcomes)
    outcomes = _run(env, 300, slow=False)
    assert outcomes.get("invalid", 0) > 0 and outcomes.get("stepped", 0) > 0


@pytest.mark.slow
def test_fuzz_env_step_long(env: gym.Env[Any, Any]) -> None:
    _run(env, 5000, slow=True)
