"""Every agent shipped in ``models/`` loads and drives the env of its vehicle (the README's commands rely on it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

MODELS = sorted((Path(__file__).resolve().parents[1] / "models").glob("*.zip"))


@pytest.mark.parametrize("path", MODELS, ids=[p.stem for p in MODELS])
def test_shipped_model_drives_its_vehicle(path: Path) -> None:
    from stable_baselines3 import PPO

    from demo_rl.finetune.vec import env_class

    vehicle = path.stem.split("_")[0]
    assert vehicle in ("car", "drone"), f"{path.name}: a shipped model's name starts with its vehicle"
    model = PPO.load(path, device="cpu")
    env = env_class(vehicle)(map="C")
    assert model.observation_space.shape == env.observation_space.shape
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        assert np.all(np.isfinite(action)) and action.shape == env.action_space.shape
        obs, *_ = env.step(action)
    env.close()


def test_the_readme_models_are_shipped() -> None:
    names = {p.name for p in MODELS}
    assert {"car_dagger_big.zip", "drone_kl.zip"} <= names
