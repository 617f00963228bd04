import dataclasses
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from demo_rl.envs.config import TRAINING_OBSERVATION, ObservationConfig
from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.finetune.config import PPOConfig
from demo_rl.pretrain.config import BCConfig, GAILConfig, PretrainConfig
from demo_rl.pretrain.run import pretrain
from demo_rl.pretrain.testing import scripted_action, write_scripted_demos

SMALL = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(64, 64))


@pytest.fixture(scope="module")
def car_demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_scripted_demos(tmp_path_factory.mktemp("demos") / "car.h5", "car", episodes=5)


def _quiet(cfg: PretrainConfig, demos: list[Path], out: Path) -> Path:
    return pretrain(cfg, demos, out, progress_bar=False, echo=lambda s: None)


def test_bc_lowers_the_loss_and_matches_the_demonstrator(car_demos: Path, tmp_path: Path) -> None:
    cfg = PretrainConfig(method="bc", ppo=SMALL, bc=BCConfig(epochs=15, batch_size=64, patience=15), eval_maps=("C",))
    policy = _quiet(cfg, [car_demos], tmp_path / "bc")
    m = json.loads((tmp_path / "bc" / "metrics.json").read_text())["bc"]
    assert m["final"]["validation"]["action_mse"] < 0.25 * m["initial"]["validation"]["action_mse"]
    assert m["trained"]["validation"]["neglogp"] < m["initial"]["validation"]["neglogp"]
    assert m["history"][-1]["train"]["neglogp"] < m["history"][0]["train"]["neglogp"]
    assert m["post_bc_std"] == 0.15
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.policies.loader import load_policy

    model = load_policy(policy)
    # Pretraining observes the paper's observation plus the standstill clock unless told otherwise.
    assert (model.card.vehicle, model.card.observation) == ("car", TRAINING_OBSERVATION)
    assert (model.card.recipe["stage"], model.card.recipe["method"]) == ("pretrain", "bc")
    assert np.allclose(np.exp(model.policy.log_std.detach().numpy()), 0.15)
    # The clone acts like the demonstrator on fresh observations.
    env = CarMazeEnv(map="C", observation=TRAINING_OBSERVATION)
    obs, _ = env.reset(seed=99)
    errs = []
    for _ in range(100):
        a, _ = model.predict(obs, deterministic=True)
        errs.append(np.abs(a - scripted_action(obs, "car")).mean())
        obs, *_ = env.step(scripted_action(obs, "car"))
    assert np.mean(errs) < 0.15
    meta = json.loads((tmp_path / "bc" / "meta.json").read_text())
    assert len(meta["demo_files"][0]["sha256"]) == 64 and meta["episodes"]["validation"]


def test_bc_policy_continues_in_finetune(car_demos: Path, tmp_path: Path) -> None:
    from demo_rl.finetune.config import FinetuneConfig, WarmupConfig
    from demo_rl.finetune.curriculum import Curriculum
    from demo_rl.finetune.train import finetune

    cfg = PretrainConfig(method="bc", ppo=SMALL, bc=BCConfig(epochs=2, batch_size=64), eval_maps=("C",))
    _quiet(cfg, [car_demos], tmp_path / "bc")
    ft = FinetuneConfig(steps=256, ppo=SMALL, warmup=WarmupConfig(rollouts=1), checkpoint_every=128)
    final = finetune(
        ft, Curriculum.single(0.2), tmp_path / "ft", init=tmp_path / "bc", progress_bar=False, echo=lambda s: None
    )
    assert final.exists()


@pytest.mark.parametrize("reward", ["gail", "mixed"])
def test_gail_runs_a_few_rounds_and_saves(car_demos: Path, tmp_path: Path, reward: str) -> None:
    cfg = PretrainConfig(
        method="gail",
        ppo=SMALL,
        gail=GAILConfig(total_timesteps=256, demo_batch_size=128, n_disc_updates_per_round=1, reward=reward),
        eval_maps=("C",),
    )
    out = tmp_path / reward
    _quiet(cfg, [car_demos], out)
    m = json.loads((out / "metrics.json").read_text())
    assert len(m["gail"]["rounds"]) == 2 and (out / "reward_net.pt").exists() and (out / "policy.zip").exists()
    # No 3000-step episode ends within two 64-step rounds: the return is that of the episodes in progress.
    for row in m["gail"]["rounds"]:
        assert np.isfinite(row["env_return_mean"]) and row["env_episodes_finished"] == 0, row
        assert row["env_return_mean"] < 0  # 64 steps of the time penalty and no goal
    meta = json.loads((out / "meta.json").read_text())
    assert meta["gail_horizon"].startswith("variable") and meta["gail_reward"] == reward


def test_gail_reports_the_env_return_of_finished_episodes(car_demos: Path) -> None:
    """With 2 s episodes, episodes end in every round: the mean is Monitor's, the env's return, not GAIL's."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.data import load_demos
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.pretrain.base import make_model
    from demo_rl.pretrain.gail import build_gail, train_gail

    cfg = PretrainConfig(method="gail", ppo=SMALL)
    venv = DummyVecEnv([lambda: Monitor(CarMazeEnv(map="C", time_limit_s=2.0)) for _ in range(2)])
    trainer = build_gail(
        make_model(cfg, venv, True), venv, load_demos(car_demos).to_trajectories(), GAILConfig(demo_batch_size=64)
    )
    rounds = train_gail(trainer, 256, progress_bar=False)["rounds"]
    returns = [r for m in venv.envs for r in m.get_episode_rewards()]
    assert rounds[-1]["env_episodes_finished"] == len(returns) >= 4  # 40-step episodes, 128 steps per env
    assert rounds[-1]["env_return_mean"] == pytest.approx(np.mean(returns[-100:]), rel=1e-6)
    assert all(np.isfinite(r["env_return_mean"]) for r in rounds)
    venv.close()


def _with_success(src: Path, dst: Path, successes: int) -> Path:
    """A copy of the demo file ``src`` whose first ``successes`` episodes are marked as reaching the goal."""
    from demo_rl.data import DemoWriter, load_demos

    demos = load_demos(src)
    with DemoWriter(dst, demos.metadata) as w:
        for i, ep in enumerate(demos.episodes):
            w.begin_episode(ep.observations[0], map_spec=ep.map_spec, driver=ep.driver, seed=ep.seed)
            for t in range(ep.num_steps):
                w.add_step(ep.actions[t], ep.observations[t + 1], ep.rewards[t], False, t == ep.num_steps - 1)
            w.end_episode(success=i < successes, time_s=ep.time_s)
    return dst


def test_bc_warns_once_with_counts_when_demos_did_not_reach_the_goal(car_demos: Path, tmp_path: Path) -> None:
    cfg = PretrainConfig(method="bc", ppo=SMALL, bc=BCConfig(epochs=1, batch_size=64), eval_maps=())
    for successes, warning in (
        (2, "warning: 3 of 5 demo episodes did not reach the goal (success false); bc imitates them as well"),
        (5, None),
    ):
        demos = _with_success(car_demos, tmp_path / f"s{successes}.h5", successes)
        lines: list[str] = []
        pretrain(cfg, [demos], tmp_path / f"bc{successes}", progress_bar=False, echo=lines.append)
        warnings_ = [line for line in lines if line.startswith("warning:")]
        if warning is None:
            assert not warnings_, warnings_
        else:
            assert len(warnings_) == 1 and warnings_[0].startswith(warning) and "\n" not in warnings_[0]


def test_input_errors(car_demos: Path, tmp_path: Path) -> None:
    with pytest.raises(DemoFileError, match="env id mismatch"):
        _quiet(PretrainConfig(vehicle="drone", ppo=SMALL), [car_demos], tmp_path / "x")
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not an hdf5 file at all")
    with pytest.raises(DemoFileError):
        _quiet(PretrainConfig(ppo=SMALL), [bad], tmp_path / "w")


def test_cli_one_line_errors(car_demos: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.app import main

    rc = main(["pretrain", "--demos", str(car_demos), "--out", str(tmp_path / "o"), "--vehicle", "drone"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err.startswith("error: env id mismatch") and "\n" not in err
    rc = main(["pretrain", "--demos", str(car_demos), "--out", str(tmp_path / "o"), "--method", "dqn"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and "'dqn' is not one" in err and "\n" not in err  # typer's usage error: one error line
    assert not (tmp_path / "o").exists()


def test_lidar_off_zeroes_the_demo_lidar(car_demos: Path, tmp_path: Path) -> None:
    from demo_rl.data import load_demos
    from demo_rl.pretrain.dataset import without_lidar

    demos = load_demos(car_demos)
    traj = demos.to_trajectories()[0]
    assert np.any(traj.obs[:, 10:] != 0)
    masked = without_lidar(traj, demos.metadata.observation_layout)
    assert np.all(masked.obs[:, 10:] == 0) and np.array_equal(masked.obs[:, :10], traj.obs[:, :10])
    from demo_rl.policies.loader import load_policy

    blind = ObservationConfig(lidar=False)
    cfg = PretrainConfig(method="bc", ppo=SMALL, bc=BCConfig(epochs=1, batch_size=64), eval_maps=(), observation=blind)
    policy = _quiet(cfg, [car_demos], tmp_path / "nolidar")
    assert load_policy(policy).card.observation == blind


def test_finetune_demo_arrays_zero_the_lidar_when_it_is_off(car_demos: Path, tmp_path: Path) -> None:
    """Fine-tuning's BC regulariser sees the demos as the policy sees the env: no lidar with ``lidar: false``."""
    from demo_rl.pretrain.dataset import load_demo_arrays

    clock = ObservationConfig(standstill_time=True)
    with_lidar, acts = load_demo_arrays([car_demos], "car", clock)
    assert with_lidar.shape[1] == 23 and np.any(with_lidar[:, 10:22] != 0)
    np.savez(tmp_path / "d.npz", obs=with_lidar, acts=acts)
    for paths in ([car_demos], [tmp_path / "d.npz"]):
        obs, got_acts = load_demo_arrays(paths, "car", ObservationConfig(lidar=False, standstill_time=True))
        assert np.all(obs[:, 10:22] == 0)
        np.testing.assert_array_equal(obs[:, :10], with_lidar[:, :10])
        np.testing.assert_array_equal(obs[:, 22:], with_lidar[:, 22:])  # the standstill clock stays
        np.testing.assert_array_equal(got_acts, acts)


@pytest.mark.parametrize(("method", "warns"), [("bc", False), ("gail", True)])
def test_batch_size_warning_only_where_ppo_rolls_out(method: str, warns: bool) -> None:
    # BC's one-env venv never fills PPO's rollout buffer: SB3's "mini-batch size" warning would only alarm.
    # GAIL's generator does roll out, so there it stays.
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.pretrain.base import make_model
    from demo_rl.pretrain.methods import get_method

    cfg = PretrainConfig(method=method, ppo=dataclasses.replace(SMALL, n_envs=1, batch_size=256))  # type: ignore[arg-type]
    venv = DummyVecEnv([lambda: CarMazeEnv(map="C")])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        make_model(cfg, venv, get_method(method).rolls_out)
    assert any("mini-batch size" in str(w.message) for w in caught) is warns


def test_the_demos_standstill_time_is_counted_as_the_env_counts_it(car_demos: Path) -> None:
    from demo_rl.data import load_demos
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.pretrain.dataset import load_demo_arrays, standstill_column, with_clock

    env = CarMazeEnv(map="C", observation={"standstill_time": True})
    obs, _ = env.reset(seed=0)
    rows = [obs]
    for action in [[0.0, 0.0]] * 10 + [[1.0, 0.3]] * 20 + [[-1.0, 0.0]] * 30:
        obs, *_ = env.step(np.array(action))
        rows.append(obs)
    seen = np.array(rows)
    column = standstill_column(seen[:, :-1], env.observation_layout)
    np.testing.assert_array_equal(column[:, 0], seen[:, -1])
    assert column.max() > 0 and (column == 0).sum() > 10  # it stood still and it moved

    demos = load_demos(car_demos)
    ep = demos.episodes[0]
    clocked, _ = load_demo_arrays([car_demos], "car", ObservationConfig(standstill_time=True))
    assert clocked.shape[1] == 23  # observation, then standstill time: the env's order
    np.testing.assert_array_equal(clocked[: ep.num_steps, :22], ep.observations[: ep.num_steps])
    np.testing.assert_array_equal(
        clocked[: ep.num_steps, 22:], standstill_column(ep.observations, env.observation_layout)[: ep.num_steps]
    )
    # The trajectories pretraining clones get the same column; without the clock they are left as they are.
    layout, traj = demos.metadata.observation_layout, demos.to_trajectories()[0]
    np.testing.assert_array_equal(
        with_clock(traj, layout, ObservationConfig(standstill_time=True)).obs[:, 22:],
        standstill_column(ep.observations, env.observation_layout),
    )
    assert with_clock(traj, layout, ObservationConfig()) is traj


def test_standstill_time_through_bc_finetune_and_evaluate(car_demos: Path, tmp_path: Path) -> None:
    from demo_rl.evaluate import EvaluationConfig, evaluate
    from demo_rl.pretrain.dataset import load_demo_arrays

    clock = ObservationConfig(standstill_time=True)
    demos = load_demo_arrays([car_demos], "car", clock)
    final = _bc_then_finetune(car_demos, tmp_path, clock, 23, demos)
    (record,) = evaluate(EvaluationConfig(vehicle="car", agents=(str(final),), maps=("C",))).records
    assert record.steps > 0  # the plain evaluation env drives it, the agent counting the clock


def _bc_then_finetune(
    car_demos: Path, tmp_path: Path, observation: ObservationConfig, dim: int, demos: tuple[np.ndarray, np.ndarray]
) -> Path:
    """BC observing ``observation`` (``dim`` observations), then fine-tuning from it: refused with a one-line
    error without that observation, run with it (and the demos for the regulariser); the final model."""
    from demo_rl.errors import ModelError
    from demo_rl.finetune.config import FinetuneConfig, WarmupConfig
    from demo_rl.finetune.curriculum import Curriculum
    from demo_rl.finetune.train import finetune
    from demo_rl.policies.loader import load_policy

    cfg = PretrainConfig(
        method="bc", ppo=SMALL, bc=BCConfig(epochs=1, batch_size=64), eval_maps=("C",), observation=observation
    )
    pretrained = load_policy(_quiet(cfg, [car_demos], tmp_path / "bc"))
    assert pretrained.card.observation == observation and pretrained.observation_space.shape == (dim,)
    ft = FinetuneConfig(
        steps=256, ppo=SMALL, warmup=WarmupConfig(rollouts=1), checkpoint_every=128, observation=ObservationConfig()
    )
    run = dict(progress_bar=False, echo=lambda s: None)
    message = f"the model observes {re.escape(observation.describe())}, this run gives lidar \\("
    with pytest.raises(ModelError, match=message):
        finetune(ft, Curriculum.single(0.2), tmp_path / "ft0", init=tmp_path / "bc", **run)  # type: ignore[arg-type]
    assert not (tmp_path / "ft0").exists()
    ft = dataclasses.replace(ft, eval_every=128, eval_episodes=1, observation=observation)
    final = finetune(ft, Curriculum.single(0.2), tmp_path / "ft", init=tmp_path / "bc", demos=demos, **run)  # type: ignore[arg-type]
    tuned = load_policy(final)
    assert tuned.card.observation == observation and tuned.observation_space.shape == (dim,)
    return final


def test_the_standstill_clock_settings_travel_with_the_model(
    car_demos: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A model's card records its clock's hold and scale: the demos, evaluation and fine-tuning use them, and a
    mismatch is a one-line error."""
    from demo_rl.agents import ModelAgent, load_agent
    from demo_rl.cli.app import main
    from demo_rl.data import load_demos
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.errors import ModelError
    from demo_rl.finetune.config import FinetuneConfig, WarmupConfig
    from demo_rl.finetune.curriculum import Curriculum
    from demo_rl.finetune.train import finetune
    from demo_rl.policies.loader import load_policy
    from demo_rl.pretrain.dataset import load_demo_arrays, standstill_column

    clock = ObservationConfig(standstill_time=True, standstill_hold=0.5, standstill_scale=8.0)
    ep = load_demos(car_demos).episodes[0]
    obs, _ = load_demo_arrays([car_demos], "car", clock)
    layout, k = CarMazeEnv(map="C").observation_layout, ep.num_steps
    np.testing.assert_array_equal(obs[:k, -1:], standstill_column(ep.observations, layout, 0.5, 8.0)[:k])
    assert not np.array_equal(obs[:k, -1:], standstill_column(ep.observations, layout)[:k])

    cfg = PretrainConfig(
        method="bc", ppo=SMALL, bc=BCConfig(epochs=1, batch_size=64), eval_maps=("C",), observation=clock
    )
    policy = _quiet(cfg, [car_demos], tmp_path / "bc")
    assert load_policy(policy).card.observation == clock
    agent = load_agent(str(policy), "car", CarMazeEnv(map="C"))  # the agent counts the clock with the model's settings
    assert isinstance(agent, ModelAgent) and agent.clock_settings == (0.5, 8.0)
    env_clock = {"standstill_time": True, "standstill_hold": 0.5, "standstill_scale": 8.0}
    agent = load_agent(str(policy), "car", CarMazeEnv(map="C", observation=env_clock))  # the env counts it
    assert isinstance(agent, ModelAgent) and agent.clock_settings is None
    mismatch = (
        r"the model observes lidar, standstill clock \(hold 0\.5 s, scale 8 s\), this run gives lidar, "
        r"standstill clock \(hold 0 s, scale 4 s\)"
    )
    with pytest.raises(ModelError, match=mismatch):
        load_agent(str(policy), "car", CarMazeEnv(map="C", observation={"standstill_time": True}))
    ft = FinetuneConfig(
        steps=128, ppo=SMALL, warmup=WarmupConfig(rollouts=1), observation=ObservationConfig(standstill_time=True)
    )
    with pytest.raises(ModelError, match=mismatch):
        finetune(ft, Curriculum.single(0.2), tmp_path / "ft", init=policy, progress_bar=False, echo=lambda s: None)
    assert not (tmp_path / "ft").exists()
    for kw in ({"standstill_hold": 0.5}, {"standstill_scale": 2.0}):
        with pytest.raises(ConfigError, match="need standstill_time"):
            ObservationConfig(**kw)  # type: ignore[arg-type]
    bad = tmp_path / "bad.yaml"
    bad.write_text("observation: {standstill_hold: 0.5}\n")
    for command in ("pretrain", "finetune"):
        rc = main([command, "--out", str(tmp_path / "never"), "--config", str(bad)])
        err = capsys.readouterr().err.strip()
        assert rc == 1 and err == "error: observation.standstill_hold and standstill_scale need standstill_time: true"
    assert not (tmp_path / "never").exists()
