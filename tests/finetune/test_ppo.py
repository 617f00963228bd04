import numpy as np
import pytest
import torch as th

from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.finetune.ppo import DemoPPO
from demo_rl.finetune.vec import LeanDummyVecEnv
from demo_rl.policies.ppo import PPOConfig, make_ppo

TINY = PPOConfig(n_envs=4, n_steps=32, batch_size=64, n_epochs=2)


def _model(cls: type, seed: int, ppo: PPOConfig = TINY) -> DemoPPO:
    """Half the envs end episodes by stalling (terminated), half by a 1.5 s time limit (truncated, bootstrapped)."""
    fns = [
        lambda: cls(map=None, difficulty=0.3, stall_timeout_s=1.0),
        lambda: cls(map=None, difficulty=0.3, stall_timeout_s=0.0, time_limit_s=1.5),
    ]
    venv = LeanDummyVecEnv([fns[i % 2] for i in range(ppo.n_envs)])
    venv.seed(seed)
    return make_ppo(ppo, venv, seed, algo=DemoPPO)


def _weights(model: DemoPPO) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in model.policy.parameters()]


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_lean_rollouts_equal_sb3_rollouts_bit_for_bit(cls: type, monkeypatch: pytest.MonkeyPatch) -> None:
    """The lean inference path collects the same buffer as SB3's loop (actions, values, log-probabilities,
    advantages; truncations bootstrapped alike) and so trains to the same weights."""
    th.set_num_threads(1)
    lean = _model(cls, 3)
    assert lean._lean_inference()
    truncations = []
    step = lean.env.step

    def counting_step(actions: np.ndarray) -> tuple:
        out = step(actions)
        truncations.extend(i for i in out[3] if i.get("TimeLimit.truncated"))
        return out

    monkeypatch.setattr(lean.env, "step", counting_step)
    lean.learn(3 * 4 * 32)
    assert truncations  # the bootstrapped branch ran
    with monkeypatch.context() as m:
        m.setattr(DemoPPO, "_lean_inference", lambda self: False)
        ref = _model(cls, 3)
        ref.learn(3 * 4 * 32)
    for name in ("observations", "actions", "values", "log_probs", "advantages", "returns", "episode_starts"):
        assert np.array_equal(getattr(lean.rollout_buffer, name), getattr(ref.rollout_buffer, name)), name
    for a, b in zip(_weights(lean), _weights(ref), strict=True):
        assert np.array_equal(a, b)


def test_default_configuration_reproduces_from_a_seed() -> None:
    """Two short runs of the default PPO configuration from one seed end with equal weights; another seed differs."""
    th.set_num_threads(1)
    d = PPOConfig()
    steps = d.n_envs * d.n_steps  # one rollout and one update
    runs = []
    for seed in (7, 7, 8):
        m = _model(CarMazeEnv, seed, d)
        m.learn(steps)
        runs.append(_weights(m))
    assert all(np.array_equal(a, b) for a, b in zip(runs[0], runs[1], strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(runs[0], runs[2], strict=True))


def test_the_mixture_head_takes_sb3s_rollout_path() -> None:
    m = _model(CarMazeEnv, 0, PPOConfig(n_envs=2, n_steps=32, batch_size=64, n_epochs=1, action_head="mixture"))
    assert not m._lean_inference()
    m.learn(64)  # SB3's own loop runs it
