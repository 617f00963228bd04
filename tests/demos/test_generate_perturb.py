"""``demos generate --perturb`` (DART): the env steps with the perturbed action, the file keeps the driver's own.

Real physics and the real human model on easy random maps; each episode is a few seconds of simulated driving.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import h5py
import numpy as np
import pytest

from demo_rl.agents import scripted_driver
from demo_rl.cli.app import main
from demo_rl.data import load_demos, validate
from demo_rl.demos.generate import generate_demos
from demo_rl.envs.registration import ENV_IDS, register_envs
from demo_rl.keymap import keys_from_state_vector, keys_to_action
from demo_rl.maps.generator import generate_map

EASY = 0.1


def _generate(out: Path, perturb: float, episodes: int = 2, seed: int = 11) -> None:
    generate_demos(
        out, vehicle="car", episodes=episodes, difficulty=EASY, seed=seed, driver="human-model",
        only_success=False, perturb=perturb,
    )  # fmt: skip


def test_labels_are_the_drivers_and_the_env_stepped_with_the_applied(tmp_path: Path) -> None:
    """Replaying the applied actions reproduces the observations, and a fresh human model fed those states
    chooses exactly the stored labels: the file holds the demonstrator's action, not the applied one."""
    out = tmp_path / "p.h5"
    _generate(out, perturb=1.0, episodes=1)
    demos = validate(out)
    ep = demos.episodes[0]
    assert ep.applied_actions is not None and ep.perturbed is not None and ep.key_states is not None
    assert 0 < ep.perturbed.sum() < ep.num_steps
    differs = np.any(ep.applied_actions != ep.actions, axis=1)
    assert differs.tolist() == ep.perturbed.astype(bool).tolist()
    for keys, label in zip(ep.key_states, ep.actions, strict=True):  # the keys are the label's
        np.testing.assert_array_equal(keys_to_action(keys_from_state_vector(keys), "car"), label)
    register_envs()
    env = gym.make(ENV_IDS["car"], map=None, difficulty=EASY)
    try:
        assert ep.seed is not None  # the generator's map object (its JSON text rounds some floats by an ulp)
        obs, _ = env.reset(seed=ep.seed, options={"map": generate_map(ep.seed, EASY, "car")})
        pilot = scripted_driver("human-model", "car", env, quantise=True, config=None)
        pilot.reset(env)
        np.testing.assert_array_equal(obs, ep.observations[0])
        for t in range(ep.num_steps):
            np.testing.assert_array_equal(pilot.act(obs, env), ep.actions[t])
            obs, *_ = env.step(ep.applied_actions[t])
            np.testing.assert_array_equal(obs, ep.observations[t + 1])
    finally:
        env.close()


def test_same_seed_same_file_and_level_zero_is_the_plain_file(tmp_path: Path) -> None:
    a, b, zero, plain = (tmp_path / n for n in ("a.h5", "b.h5", "zero.h5", "plain.h5"))
    for out in (a, b):
        _generate(out, perturb=0.5)
    _generate(zero, perturb=0.0)
    generate_demos(plain, vehicle="car", episodes=2, difficulty=EASY, seed=11, driver="human-model", only_success=False)
    da, db, dz, dp = (load_demos(p) for p in (a, b, zero, plain))
    for ea, eb in zip(da.episodes, db.episodes, strict=True):
        for name in ("observations", "actions", "applied_actions", "perturbed", "key_states", "rewards"):
            np.testing.assert_array_equal(getattr(ea, name), getattr(eb, name))
    assert da.metadata.perturbation == db.metadata.perturbation and da.metadata.schema_version == 3
    assert any(ep.perturbed is not None and ep.perturbed.any() for ep in da.episodes)
    assert dz.metadata == dp.metadata.__class__(**{**dp.metadata.__dict__, "created_utc": dz.metadata.created_utc})
    for ez, ep in zip(dz.episodes, dp.episodes, strict=True):
        assert ez.applied_actions is None and ez.perturbed is None
        for name in ("observations", "actions", "key_states", "rewards"):
            np.testing.assert_array_equal(getattr(ez, name), getattr(ep, name))
    with h5py.File(zero) as f:
        assert f.attrs["schema_version"] == 1 and "perturbation" not in f.attrs


def test_cli_and_appending_needs_the_same_level(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.h5"
    args = ["demos", "generate", "--driver", "human-model", "--episodes", "1", "--difficulty", "0.1", "--out", str(out)]
    assert main([*args, "--perturb", "0.5", "--no-progress", "--keep-failures"]) == 0
    assert main(["demos", "info", str(out)]) == 0
    assert "perturbed (level 0.5):" in capsys.readouterr().out
    assert main([*args, "--perturb", "1.0", "--no-progress", "--keep-failures", "--append"]) == 1
    assert "perturbation settings differ" in capsys.readouterr().err
    assert main([*args, "--perturb", "1.5", "--no-progress"]) != 0
