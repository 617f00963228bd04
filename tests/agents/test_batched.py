"""The exact forward pass (demo_rl.agents.batched.ExactForward): bitwise the same actions whatever the batch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from demo_rl.agents.batched import ExactForward
from demo_rl.config import project_file
from demo_rl.policies.ensemble import build_ensemble, load_model
from demo_rl.policies.ppo import PPOConfig
from demo_rl.policies.testing import tiny_model, tiny_residual_model

BATCHES = (2, 7, 64, 257)


def _observations(model: object, n: int, seed: int = 0) -> np.ndarray:
    space = model.observation_space  # type: ignore[attr-defined]
    rng = np.random.default_rng(seed)
    low, high = np.maximum(space.low, -5.0), np.minimum(space.high, 5.0)
    return rng.uniform(low, high, size=(n, *space.shape)).astype(np.float32)


def _check_bitwise(model: object, n: int) -> None:
    forward = ExactForward(model)
    obs = _observations(model, n)
    single = np.concatenate([forward(obs[i : i + 1]) for i in range(n)])
    assert single.dtype == np.float32 and single.shape == (n, 2)
    for size in BATCHES:
        batch = np.concatenate([forward(obs[i : i + size]) for i in range(0, n, size)])
        assert np.array_equal(batch.view(np.uint32), single.view(np.uint32)), f"batch {size} differs"
    whole = forward(obs)
    assert np.array_equal(whole.view(np.uint32), single.view(np.uint32))


def test_the_shipped_car_model_acts_bitwise_alike_in_every_batch_size() -> None:
    """models/car.zip (a mixture head, 3 × 512 ReLU): 600 observations one by one and in batches of 2 to 600."""
    _check_bitwise(load_model(project_file("models/car.zip")), 600)


def test_a_gaussian_tanh_policy_and_an_ensemble_act_bitwise_alike_in_every_batch_size(tmp_path: Path) -> None:
    ppo = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(64, 64), log_std_init=-1.0)
    a = tiny_model(tmp_path / "a.zip", ppo=ppo, seed=1)
    b = tiny_model(tmp_path / "b.zip", ppo=ppo, seed=2)
    _check_bitwise(load_model(a), 1500)
    _check_bitwise(build_ensemble([a, b], tmp_path / "ens.zip"), 800)


@pytest.mark.parametrize("head", ["gaussian", "mixture"])
def test_a_residual_over_its_frozen_start_policy_acts_bitwise_alike_in_every_batch_size(
    head: str, tmp_path: Path
) -> None:
    """Its base (a Gaussian or mixture clone) and its correction (drawn, not zero) through the float64 modules."""
    ppo = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(64, 64), log_std_init=-1.0, action_head=head)
    clone = tiny_model(tmp_path / "clone.zip", ppo=ppo, seed=4)
    model = load_model(tiny_residual_model(tmp_path / "res.zip", clone, scale=0.3, correction_std=0.3, seed=5))
    _check_bitwise(model, 600)
    assert ExactForward(model)._lean is None  # (the modules' path)
    obs = _observations(model, 300, seed=6)
    gap = np.abs(ExactForward(model)(obs) - ExactForward(load_model(clone))(obs))
    assert 0.01 < gap.max() <= 0.3 + 1e-6  # a correction, within its bound


def test_the_exact_pass_is_within_float32_rounding_of_sb3s_predict(tmp_path: Path) -> None:
    """It computes what SB3 computes (the float32 pass rounds differently, by a few ulps, not more)."""
    model = load_model(project_file("models/car.zip"))
    obs = _observations(model, 200, seed=3)
    exact = ExactForward(model)(obs)
    sb3 = np.stack([model.predict(o, deterministic=True)[0] for o in obs])
    assert np.max(np.abs(exact - sb3)) < 1e-4


def test_a_model_without_a_torch_policy_is_asked_row_by_row() -> None:
    class Fixed:
        class action_space:
            low = np.full(2, -1.0, dtype=np.float32)
            high = np.full(2, 1.0, dtype=np.float32)

        def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
            assert obs.shape == (3,)
            return np.array([obs[0], -obs[1]], dtype=np.float32), None

    out = ExactForward(Fixed())(np.array([[0.5, 0.25, 0.0], [1.0, -1.0, 0.0]], dtype=np.float32))
    assert out.tolist() == [[0.5, -0.25], [1.0, 1.0]]


@pytest.mark.parametrize("size", [1, 5])
def test_clipped_to_the_action_space(size: int, tmp_path: Path) -> None:
    ppo = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(8,), log_std_init=-1.0)
    model = load_model(tiny_model(tmp_path / "m.zip", ppo=ppo))
    out = ExactForward(model)(_observations(model, size) * 1e3)
    assert out.min() >= -1.0 and out.max() <= 1.0


def _check_lean(model: object, n: int) -> None:
    """The lean pass (bare tensor operations) against the float64 modules, bitwise, at every batch size."""
    forward = ExactForward(model)
    assert forward._lean is not None, "the model should take the lean pass"
    obs = _observations(model, n, seed=5)
    modules = np.clip(forward.module_actions(obs), forward._low, forward._high)
    lean = forward(obs)
    assert np.array_equal(lean.view(np.uint32), modules.view(np.uint32))
    for size in (1, 3, 100):
        parts = np.concatenate([forward(obs[i : i + size]) for i in range(0, min(n, 600), size)])
        assert np.array_equal(parts.view(np.uint32), modules[: len(parts)].view(np.uint32)), f"batch {size}"


def test_the_lean_pass_gives_the_modules_actions_bitwise_for_the_shipped_models() -> None:
    """models/car.zip (a mixture head, ReLU) and models/drone.zip (a Gaussian, Tanh), 4000 observations each."""
    _check_lean(load_model(project_file("models/car.zip")), 4000)
    _check_lean(load_model(project_file("models/drone.zip")), 4000)


def test_the_lean_pass_gives_the_modules_actions_bitwise_for_a_fresh_ppo_policy(tmp_path: Path) -> None:
    ppo = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(64, 64), log_std_init=-1.0)
    _check_lean(load_model(tiny_model(tmp_path / "a.zip", ppo=ppo, seed=3)), 4000)


def test_an_ensemble_and_an_unknown_layer_take_the_modules(tmp_path: Path) -> None:
    ppo = PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(16,), log_std_init=-1.0)
    a = tiny_model(tmp_path / "a.zip", ppo=ppo, seed=1)
    b = tiny_model(tmp_path / "b.zip", ppo=ppo, seed=2)
    assert ExactForward(build_ensemble([a, b], tmp_path / "ens.zip"))._lean is None
    model = load_model(a)
    from torch import nn

    from demo_rl.agents.batched import LeanActor, _Actor, _torch_policy

    actor = _Actor(_torch_policy(model))
    actor.mlp = nn.Sequential(*actor.mlp, nn.ELU())
    assert LeanActor.build(actor) is None
