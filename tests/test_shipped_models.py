"""The four shipped agents load safely from their cards, drive their vehicle and reproduce their model cards'
evaluation (``models/README.md``)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").rglob("*.zip"))
SHIPPED = {"car.zip": "car", "drone.zip": "drone", "baselines/car_ppo.zip": "car", "baselines/drone_ppo.zip": "drone"}


def test_exactly_the_four_agents_are_shipped_small_and_without_optimiser_moments() -> None:
    assert {p.relative_to(ROOT / "models").as_posix() for p in MODELS} == set(SHIPPED)
    assert not list((ROOT / "models").rglob("*.py"))
    assert sum(p.stat().st_size for p in (ROOT / "models").rglob("*") if p.is_file()) < 20 * 2**20
    for path in MODELS:
        with zipfile.ZipFile(path) as zf:
            card = json.loads(zf.read("card.json"))
            assert card["format"] == "demo-rl-model" and card["recipe"]["steps"] > 0
            assert zf.getinfo("policy.optimizer.pth").file_size < 10_000, path  # a fresh optimiser's state


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_model_loads_from_its_card_and_drives_its_vehicle(name: str) -> None:
    from demo_rl.agents import load_agent
    from demo_rl.envs.registration import env_class

    vehicle = SHIPPED[name]
    env = env_class(vehicle)(map="C")
    agent = load_agent(str(ROOT / "models" / name), vehicle, env)  # as `demo-rl evaluate` loads it
    obs, _ = env.reset(seed=0)
    agent.reset(env)
    for _ in range(20):
        action = agent.act(obs, env)
        assert np.all(np.isfinite(action)) and action.shape == env.action_space.shape
        obs, *_ = env.step(action)
    env.close()


def test_loading_a_shipped_model_never_reads_the_pickled_data(monkeypatch: pytest.MonkeyPatch) -> None:
    """The loader reads card.json and policy.pth only: SB3's cloudpickled ``data`` entry is never opened."""
    from demo_rl.policies.loader import load_policy

    opened: list[str] = []
    original = zipfile.ZipFile.open

    def spy(self: zipfile.ZipFile, name: str | zipfile.ZipInfo, *args: Any, **kwargs: Any) -> Any:
        opened.append(name if isinstance(name, str) else name.filename)
        return original(self, name, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "open", spy)  # ZipFile.read opens the entry too
    for name in SHIPPED:
        load_policy(ROOT / "models" / name)
    assert set(opened) == {"card.json", "policy.pth"}


@pytest.mark.parametrize(("name", "map_name", "time_s"), [("car.zip", "D", 8.55), ("drone.zip", "B", 47.35)])
def test_the_recommended_agents_reproduce_their_cards(name: str, map_name: str, time_s: float) -> None:
    from demo_rl.evaluate import EvaluationConfig, evaluate

    vehicle = SHIPPED[name]
    config = EvaluationConfig(vehicle=vehicle, agents=(str(ROOT / "models" / name),), maps=(map_name,))
    (got,) = evaluate(config).records
    assert got.success and got.time_s == time_s
