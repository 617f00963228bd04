import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from demo_rl.envs.car import CarMazeEnv
from demo_rl.finetune.vec import LeanDummyVecEnv


def test_lean_vec_env_steps_exactly_like_dummy_vec_env() -> None:
    """Same observations, rewards, dones and infos (terminal observations and automatic resets included), and
    the infos it returns are not shared with later steps."""

    def fns() -> list:
        return [lambda: CarMazeEnv(map=None, difficulty=0.3, stall_timeout_s=1.0) for _ in range(3)]

    ref, lean = DummyVecEnv(fns()), LeanDummyVecEnv(fns())
    ref.seed(5)
    lean.seed(5)
    assert np.array_equal(ref.reset(), lean.reset())
    rng = np.random.default_rng(0)
    dones_seen = 0
    for _ in range(60):
        a = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        o0, r0, d0, i0 = ref.step(a)
        o1, r1, d1, i1 = lean.step(a)
        assert np.array_equal(o0, o1) and np.array_equal(r0, r1) and np.array_equal(d0, d1)
        for x, y in zip(i0, i1, strict=True):
            assert x.keys() == y.keys()
            for k in x:
                assert np.array_equal(x[k], y[k]), k
        dones_seen += int(d1.sum())
    assert dones_seen >= 3  # every env stalled and reset at least once (1 s = 20 steps)
    first = lean.step(np.zeros((3, 2), np.float32))[3]
    second = lean.step(np.zeros((3, 2), np.float32))[3]
    assert first[0] is not second[0] and first[0]["time_s"] != second[0]["time_s"]
