"""Bad input becomes a one-line DemoRLError (and ``error: ...`` with exit code 1 from the CLI)."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest
import typer
from typer.testing import CliRunner

from demo_rl.cli.evaluate import register
from demo_rl.envs.registration import ENV_IDS
from demo_rl.errors import ConfigError, MapError, ModelError
from demo_rl.evaluate import EvaluationConfig, evaluate, load_agent
from demo_rl.evaluate.agents import MEMORY_OPTIONS as MEMORY
from demo_rl.maps.io import save_map
from demo_rl.maps.model import MazeMap


@pytest.fixture(scope="module")
def car_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An untrained PPO model for the car env (a few kB)."""
    from stable_baselines3 import PPO

    env = gym.make(ENV_IDS["car"], map="C")
    path = tmp_path_factory.mktemp("models") / "car_ppo.zip"
    PPO("MlpPolicy", env, n_steps=64, batch_size=64, device="cpu", seed=0, policy_kwargs={"net_arch": [8]}).save(path)
    return path


def test_unknown_map_and_agent() -> None:
    with pytest.raises(MapError, match="unknown map 'Z'"):
        evaluate(EvaluationConfig(maps=("Z",)))
    env = gym.make(ENV_IDS["car"], map="C")
    with pytest.raises(ConfigError, match="unknown agent 'pilot'"):
        load_agent("pilot", "car", env)
    with pytest.raises(ConfigError, match="no maps"):
        EvaluationConfig(maps=())
    with pytest.raises(ConfigError, match="difficulty"):
        EvaluationConfig(random_maps=1, difficulty=2.0)


def test_a_run_folder_stands_for_its_policy(tmp_path: Path, car_model: Path) -> None:
    import shutil

    from demo_rl.envs.rollout import ModelAgent

    env = gym.make(ENV_IDS["car"], map="C")
    run = tmp_path / "run"
    run.mkdir()
    with pytest.raises(ModelError, match=r"no policy\.zip or model\.zip in this run folder"):
        load_agent(str(run), "car", env)
    shutil.copy(car_model, run / "policy.zip")
    assert isinstance(load_agent(str(run), "car", env), ModelAgent)


def test_unreadable_models(tmp_path: Path) -> None:
    env = gym.make(ENV_IDS["car"], map="C")
    with pytest.raises(ModelError, match="no such model file"):
        load_agent(str(tmp_path / "missing.zip"), "car", env)
    text = tmp_path / "notes.zip"
    text.write_text("not a model")
    with pytest.raises(ModelError, match="not a zip file"):
        load_agent(str(text), "car", env)
    import zipfile

    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(ModelError, match="cannot load the model"):
        load_agent(str(empty), "car", env)


def test_model_must_fit_the_env(car_model: Path, tmp_path: Path, wall_map: MazeMap) -> None:
    drone_env = gym.make(ENV_IDS["drone"], map="C")
    with pytest.raises(ModelError, match=r"shape \(22,\) \(a car model\), the drone env gives \(35,\)"):
        load_agent(str(car_model), "drone", drone_env)
    shipped = Path(__file__).resolve().parents[2] / "models" / "car_hold3.zip"  # 23 observations (the clock)
    with pytest.raises(ModelError, match=r"shape \(23,\) \(a car model\), the drone env gives \(35,\)"):
        load_agent(str(shipped), "drone", drone_env)
    other_layout = gym.make(ENV_IDS["car"], map="C", n_checkpoints=3)
    with pytest.raises(ModelError, match="expects observations of shape"):
        load_agent(str(car_model), "car", other_layout)
    # A model that fits drives (deterministically) and gets records like any agent.
    path = save_map(wall_map, tmp_path / "wall.json")
    config = EvaluationConfig(vehicle="car", agents=(str(car_model),), maps=(str(path),))
    (r,) = evaluate(config).records
    assert r.agent == "car_ppo" and r.time_s <= 150.0
    assert evaluate(config).records == [r]


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)

    @app.callback()
    def root() -> None:
        """Test app."""

    return app


def test_cli_writes_json_table_and_plots(tmp_path: Path, wall_map: MazeMap) -> None:
    path = save_map(wall_map, tmp_path / "wall.json")
    out = tmp_path / "out.json"
    res = CliRunner().invoke(
        _app(),
        [
            "evaluate",
            "--vehicle",
            "drone",
            "--maps",
            str(path),
            "--compare",
            "heuristic-quantised",
            "--json",
            str(out),
            "--plot",
            str(tmp_path / "p"),
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "heuristic-quantised" in res.output and "wall" in res.output
    doc = json.loads(out.read_text())
    assert [e["agent"] for e in doc["episodes"]] == ["heuristic", "heuristic-quantised"]
    assert doc["meta"]["eval_seed_offset"] == 10_000_000 and doc["meta"]["vehicle"] == "drone"
    assert len(list((tmp_path / "p").glob("*.png"))) == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--maps", "Z"], "error: unknown map 'Z'"),
        (["--agent", "nobody.zip", "--maps", "C"], "error: nobody.zip: no such model file"),
        (["--random", "2", "--difficulty", "3"], "error: difficulty must be in [0, 1], got 3.0"),
    ],
)
def test_cli_bad_input_is_one_line(args: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.app import main

    assert main(["evaluate", *args]) == 1
    err = capsys.readouterr().err.strip()
    assert err == message or (err.startswith(message) and "\n" not in err)


def test_cli_vehicle_is_a_choice(capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.app import main

    assert main(["evaluate", "--vehicle", "boat", "--maps", "C"]) == 2  # typer's usage error, before any episode
    err = " ".join(capsys.readouterr().err.replace("│", " ").split())
    assert "'boat' is not one of 'car', 'drone'" in err


@pytest.mark.parametrize(
    "memory", [{"previous_action": True}, {"standstill_time": True}, {"previous_action": True, "standstill_time": True}]
)
def test_a_model_that_observes_its_own_memory_drives_the_plain_envs(tmp_path: Path, memory: dict[str, bool]) -> None:
    from stable_baselines3 import PPO

    from demo_rl.envs.rollout import ModelAgent, run_episode

    env = gym.make(ENV_IDS["car"], map="C", **memory)
    path = tmp_path / "prev.zip"
    PPO("MlpPolicy", env, n_steps=64, batch_size=64, device="cpu", seed=3, policy_kwargs={"net_arch": [8]}).save(path)
    agent = load_agent(str(path), "car", gym.make(ENV_IDS["car"], map="C"))
    assert isinstance(agent, ModelAgent)
    assert (agent.previous_action, agent.standstill_time) == tuple(memory.get(k, False) for k in MEMORY)
    # The agent appends what the env would have: the same episode as the model on an env that observes it.
    (r,) = evaluate(EvaluationConfig(vehicle="car", agents=(str(path),), maps=("C",), seed=4)).records
    own = run_episode(ModelAgent(PPO.load(path, device="cpu")), env, r.seed).info
    assert (r.time_s if r.success else None, r.collisions, r.path_length_m, r.checkpoints_passed) == (
        own["time_s"] if own["success"] else None,
        own["collisions"],
        round(own["path_length_m"], 6),
        own["checkpoints_passed"],
    )
    assert r.path_length_m > 1.0  # it moved: the comparison is not between two cars standing still
    if memory == {"previous_action": True}:  # 24 observations of another layout (a fifth checkpoint) are not
        with pytest.raises(ModelError, match="observation bounds differ"):  # taken for a previous action
            load_agent(str(path), "car", gym.make(ENV_IDS["car"], map="C", n_checkpoints=5))
