"""Every agent shipped in ``models/`` loads and drives the env of its vehicle (the README's commands rely on it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

MODELS = sorted((Path(__file__).resolve().parents[1] / "models").glob("*.zip"))


@pytest.mark.parametrize("path", MODELS, ids=[p.stem for p in MODELS])
def test_shipped_model_drives_its_vehicle(path: Path) -> None:
    from demo_rl.evaluate import load_agent
    from demo_rl.envs.registration import env_class

    vehicle = path.stem.split("_")[0]
    assert vehicle in ("car", "drone"), f"{path.name}: a shipped model's name starts with its vehicle"
    env = env_class(vehicle)(map="C")
    agent = load_agent(str(path), vehicle, env)  # as `demo-rl evaluate` loads it (memory slots included)
    obs, _ = env.reset(seed=0)
    agent.reset(env)
    for _ in range(20):
        action = agent.act(obs, env)
        assert np.all(np.isfinite(action)) and action.shape == env.action_space.shape
        obs, *_ = env.step(action)
    env.close()


def test_the_readme_models_are_shipped() -> None:
    names = {p.name for p in MODELS}
    assert {
        "car_distil_ppo.zip",
        "car_residual.zip",
        "drone_residual.zip",
        "car_ensemble.zip",
        "car_hold3.zip",
        "car_hold3_seed0.zip",
        "car_hold.zip",
        "car_clock.zip",
        "car_dagger_big.zip",
        "drone_kl.zip",
    } <= names


def test_the_shipped_car_ensemble_drives_map_d_as_its_evaluation_recorded() -> None:
    """The ensemble zip (four members voting) reproduces its committed episode on D, step for step."""
    import json

    from demo_rl.evaluate import EvaluationConfig, evaluate

    root = Path(__file__).resolve().parents[1] / "models"
    recorded = json.loads((root / "car_ensemble" / "eval" / "maps.json").read_text())["episodes"]
    (want,) = [r for r in recorded if r["map"] == "D" and r["agent"] == "car_ensemble"]
    config = EvaluationConfig(vehicle="car", agents=(str(root / "car_ensemble.zip"),), maps=("D",))
    (got,) = evaluate(config).records
    assert got.success and (got.time_s, got.collisions) == (want["time_s"], want["collisions"])


def test_the_shipped_car_residual_drives_map_b_as_its_evaluation_recorded() -> None:
    """The residual car (the heuristic driver plus the model's correction) reproduces its committed episode on B,
    the built-in map where it beats the heuristic, and the same episode without the correction is the
    heuristic's slower one."""
    import json

    from demo_rl.evaluate import EvaluationConfig, evaluate

    root = Path(__file__).resolve().parents[1] / "models"
    recorded = json.loads((root / "car_residual" / "eval" / "maps.json").read_text())["episodes"]
    want = {r["agent"]: r for r in recorded if r["map"] == "B"}
    config = EvaluationConfig(vehicle="car", agents=(str(root / "car_residual.zip"), "heuristic"), maps=("B",))
    got = {r.agent: r for r in evaluate(config).records}
    for agent in ("car_residual", "heuristic"):
        assert got[agent].success and got[agent].time_s == want[agent]["time_s"], agent
    assert got["car_residual"].time_s < got["heuristic"].time_s
