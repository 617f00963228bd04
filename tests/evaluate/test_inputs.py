"""Bad input becomes a one-line DemoRLError (and ``error: ...`` with exit code 1 from the CLI)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from demo_rl.agents import load_agent
from demo_rl.cli.evaluate import register
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.envs.registration import ENV_IDS
from demo_rl.errors import ConfigError, MapError, ModelError
from demo_rl.evaluate import EvaluationConfig, evaluate
from demo_rl.maps.io import save_map
from demo_rl.maps.model import MazeMap


@pytest.fixture(scope="module")
def car_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An untrained model zip (with its card) for the car env (a few kB)."""
    from demo_rl.policies.testing import tiny_model

    return tiny_model(tmp_path_factory.mktemp("models") / "car_ppo.zip", "car")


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

    from demo_rl.agents import ModelAgent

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
    with pytest.raises(ModelError, match="not a model zip file"):
        load_agent(str(text), "car", env)
    import zipfile

    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(ModelError, match=r"no card\.json model card"):
        load_agent(str(empty), "car", env)


def test_model_must_fit_the_env(car_model: Path, tmp_path: Path, wall_map: MazeMap) -> None:
    drone_env = gym.make(ENV_IDS["drone"], map="C")
    with pytest.raises(ModelError, match="a car model cannot drive the drone"):
        load_agent(str(car_model), "drone", drone_env)
    shipped = Path(__file__).resolve().parents[2] / "models" / "car.zip"  # 23 observations (the clock)
    with pytest.raises(ModelError, match="a car model cannot drive the drone"):
        load_agent(str(shipped), "drone", drone_env)
    no_lidar = gym.make(ENV_IDS["car"], map="C", observation={"lidar": False})
    with pytest.raises(ModelError, match="the model observes lidar, this run gives no lidar"):
        load_agent(str(car_model), "car", no_lidar)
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

    assert main(["evaluate", "--vehicle", "boat", "--maps", "C"]) == 1  # a usage error: one line, before any episode
    err = " ".join(capsys.readouterr().err.replace("│", " ").split())
    assert "'boat' is not one of 'car', 'drone'" in err


@pytest.mark.parametrize("clock", [{}, {"standstill_hold": 0.5, "standstill_scale": 8.0}])
def test_a_model_that_observes_the_standstill_clock_drives_the_plain_envs(
    tmp_path: Path, clock: dict[str, float]
) -> None:
    from demo_rl.agents import ModelAgent
    from demo_rl.agents.evaluator import run_episode
    from demo_rl.envs.config import ObservationConfig
    from demo_rl.policies.loader import load_policy
    from demo_rl.policies.testing import tiny_model

    observation = ObservationConfig(standstill_time=True, **clock)
    path = tiny_model(tmp_path / "clock.zip", "car", observation=observation, seed=3)
    agent = load_agent(str(path), "car", gym.make(ENV_IDS["car"], map="C"))
    assert isinstance(agent, ModelAgent)
    assert agent.clock_settings == (observation.standstill_hold, observation.standstill_scale)
    # The agent appends what the env would have: the same episode as the model on an env that observes it.
    (r,) = evaluate(EvaluationConfig(vehicle="car", agents=(str(path),), maps=("C",), seed=4)).records
    env = gym.make(ENV_IDS["car"], map="C", observation=observation)
    own = run_episode(ModelAgent(load_policy(path)), env, r.seed).info
    assert (r.time_s if r.success else None, r.collisions, r.path_length_m, r.checkpoints_passed) == (
        own["time_s"] if own["success"] else None,
        own["collisions"],
        round(own["path_length_m"], 6),
        own["checkpoints_passed"],
    )
    assert r.path_length_m > 1.0  # it moved: the comparison is not between two cars standing still
    other = gym.make(ENV_IDS["car"], map="C", observation={"standstill_time": True, "standstill_hold": 2.0})
    with pytest.raises(ModelError, match="the model observes lidar, standstill clock"):
        load_agent(str(path), "car", other)


@pytest.mark.parametrize(
    "options",
    [
        {"standstill_time": True},
        {"standstill_time": True, "standstill_hold": 1.0, "standstill_scale": 8.0},
    ],
)
def test_a_model_agent_appends_the_standstill_clock_the_env_would(options: dict[str, Any]) -> None:
    """ModelAgent on a plain env builds each observation exactly as the env with the clock observes it."""
    from gymnasium import spaces

    from demo_rl.agents import ModelAgent

    class Scripted:  # stands in for an SB3 model: records what it is shown, acts from a script
        action_space = spaces.Box(-1.0, 1.0, (2,))

        def __init__(self) -> None:
            self.seen: list[np.ndarray] = []

        def predict(self, obs: np.ndarray, deterministic: bool) -> tuple[np.ndarray, None]:
            self.seen.append(np.array(obs, copy=True))
            return np.array(_STAND_DRIVE_REVERSE[len(self.seen) - 1]), None

    for cls in (CarMazeEnv, DroneMazeEnv):
        plain, wide = cls(map="C"), cls(map="C", observation=options)
        model = Scripted()
        agent = ModelAgent(model, clock=(options.get("standstill_hold", 0.0), options.get("standstill_scale", 4.0)))
        for episode in range(2):  # the second checks that reset clears the memory
            obs, _ = plain.reset(seed=episode)
            expected, _ = wide.reset(seed=episode)
            agent.reset(plain)
            model.seen.clear()
            for _ in range(len(_STAND_DRIVE_REVERSE)):
                action = agent.act(obs, plain)
                np.testing.assert_array_equal(model.seen[-1], expected)
                obs, *_ = plain.step(action)
                expected, *_ = wide.step(action)
            extra = np.array(model.seen)[:, plain.observation_space.shape[0] :]
            assert len(np.unique(extra.round(4), axis=0)) >= 3  # the appended slots did change


# On map C: stand 20 steps, drive forward 15, full reverse 30 (through a standstill while braking, then into the
# wall behind), stand 100 (against that wall: the clock reaches 4 s after 80 steps).
_STAND_DRIVE_REVERSE = [[0.0, 0.0]] * 20 + [[1.0, 0.0]] * 15 + [[-1.0, 0.0]] * 30 + [[0.0, 0.0]] * 100
