import json
from pathlib import Path

import numpy as np
import pytest
import torch as th

from demo_rl.errors import ConfigError
from demo_rl.finetune.config import PPOConfig
from demo_rl.pretrain.config import BCConfig, DAggerConfig, PretrainConfig
from demo_rl.pretrain.dagger import beta, collect_round
from demo_rl.pretrain.run import pretrain

SMALL = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=2, net_arch=(64, 64))
TINY = DAggerConfig(
    rounds=2,
    expert_episodes=3,
    episodes_per_round=2,
    epochs_per_round=3,
    validation_maps=2,
    difficulty_min=0.2,
    difficulty_max=0.4,
    beta_rampdown_rounds=2,
)


def _quiet(cfg: PretrainConfig, out: Path, demos: list[Path] | None = None) -> Path:
    return pretrain(cfg, demos or [], out, progress_bar=False, echo=lambda s: None)


def test_beta_ramps_down_like_imitations_linear_schedule() -> None:
    assert [beta(r, 3) for r in range(5)] == [1.0, pytest.approx(2 / 3), pytest.approx(1 / 3), 0.0, 0.0]
    assert [beta(r, 0) for r in range(3)] == [1.0, 0.0, 0.0]


def _policy(observation: object = None):
    """An untrained policy for the car with ``observation`` (default: pretraining's, with the standstill clock)."""
    from stable_baselines3 import PPO

    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.envs.config import TRAINING_OBSERVATION

    env = CarMazeEnv(map=None, observation=observation or TRAINING_OBSERVATION)
    return PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0).policy


def test_collection_labels_learner_states_with_the_expert() -> None:
    from demo_rl.drivers import make_driver
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.maps.generator import generate_map

    env = CarMazeEnv(map=None, stall_timeout_s=4.0)
    expert = make_driver("heuristic", "car", env)
    policy = _policy(env.config.observation)
    maps = [(123, 0.3)]
    rng = np.random.default_rng(0)
    by_expert = collect_round(policy, env, expert, maps, 1.0, rng)
    assert by_expert.steps_by_learner == 0 and by_expert.successes == 1
    # β = 1 is exactly the expert's own episode.
    obs, _ = env.reset(seed=123, options={"map": generate_map(123, 0.3, "car")})
    expert.reset(env)
    for t in range(20):
        a = expert.act(obs, env)
        assert np.allclose(by_expert.obs[t], obs) and np.allclose(by_expert.acts[t], np.clip(a, -1, 1))
        obs, *_ = env.step(a)
    # β = 0: the untrained learner drives every step (and gets stuck), the labels are still the expert's.
    by_learner = collect_round(policy, env, expert, maps, 0.0, rng)
    assert by_learner.steps_by_learner == len(by_learner.obs) and by_learner.successes == 0
    assert np.all(np.abs(by_learner.acts) <= 1.0)
    learner_acts = np.stack([policy.predict(o, deterministic=True)[0] for o in by_learner.obs[:50]])
    assert not np.allclose(np.clip(learner_acts, -1, 1), by_learner.acts[:50], atol=0.05)
    assert not np.allclose(by_learner.obs[:50], by_expert.obs[:50])


def test_dagger_pretrains_without_demos_and_is_deterministic(tmp_path: Path) -> None:
    cfg = PretrainConfig(method="dagger", ppo=SMALL, bc=BCConfig(batch_size=64), dagger=TINY, eval_maps=("C",))
    path = _quiet(cfg, tmp_path / "a")
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())["dagger"]
    rows = m["history"]
    assert [r["round"] for r in rows] == [0, 1, 2] and [r["beta"] for r in rows] == [1.0, 0.5, 0.0]
    assert rows[0]["learner_steps"] == 0 and rows[2]["learner_steps"] == rows[2]["round_steps"] > 0
    assert [r["aggregated_steps"] for r in rows] == list(np.cumsum([r["round_steps"] for r in rows]))
    assert all(0.0 <= r["validation_success_rate"] <= 1.0 for r in rows)
    assert m["best_round"] in (0, 1, 2)
    assert sorted(p.name for p in (tmp_path / "a" / "rounds").iterdir()) == [f"round_{r}.zip" for r in range(3)]
    data = np.load(tmp_path / "a" / "dagger_data.npz")
    assert data["obs"].shape == (m["aggregated_steps"], 23) and data["acts"].shape == (m["aggregated_steps"], 2)
    from demo_rl.envs.config import TRAINING_OBSERVATION
    from demo_rl.policies.loader import load_policy

    model = load_policy(path)
    assert (model.card.vehicle, model.card.observation, model.card.residual.enabled) == (
        "car",
        TRAINING_OBSERVATION,
        False,
    )
    assert (model.card.recipe["stage"], model.card.recipe["method"]) == ("pretrain", "dagger")
    assert model.card.policy.net_arch == (64, 64)
    for r in range(3):  # every round's policy is a carded model zip too
        assert load_policy(tmp_path / "a" / "rounds" / f"round_{r}.zip").card == model.card
    # policy.zip is the best round's policy with the std set after training
    best = load_policy(tmp_path / "a" / "rounds" / f"round_{m['best_round']}.zip").policy.state_dict()
    kept = model.policy.state_dict()
    assert all(th.equal(best[k], kept[k]) for k in kept if k != "log_std")
    assert np.allclose(np.exp(model.policy.log_std.detach().numpy()), 0.15)
    # The clone is closer to the expert's labels than an untrained policy is.
    pred = model.policy.predict(data["obs"], deterministic=True)[0]
    untrained = _policy().predict(data["obs"], deterministic=True)[0]
    assert ((pred - data["acts"]) ** 2).mean() < 0.5 * ((untrained - data["acts"]) ** 2).mean()
    _quiet(cfg, tmp_path / "b")
    again = np.load(tmp_path / "b" / "dagger_data.npz")
    assert np.array_equal(again["obs"], data["obs"]) and np.array_equal(again["acts"], data["acts"])
    timings = ("collect_s", "train_s", "validate_s")
    rerun = json.loads((tmp_path / "b" / "metrics.json").read_text())["dagger"]["history"]
    assert [{k: v for k, v in r.items() if k not in timings} for r in rerun] == [
        {k: v for k, v in r.items() if k not in timings} for r in rows
    ]


def test_dagger_config_errors_and_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.app import main

    with pytest.raises(ConfigError, match="needs demo files"):
        _quiet(PretrainConfig(method="bc", ppo=SMALL), tmp_path / "x")
    rc = main(["pretrain", "--out", str(tmp_path / "o"), "--method", "gail"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err == "error: --method gail needs demo files (--demos)"
    bad = tmp_path / "bad.yaml"
    bad.write_text("dagger: {rounds: 2, betas: 3}\n")
    rc = main(["pretrain", "--out", str(tmp_path / "o"), "--method", "dagger", "--config", str(bad)])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and "betas" in err and "\n" not in err
    bad.write_text("dagger: {expert_margin: -0.5}\n")
    rc = main(["pretrain", "--out", str(tmp_path / "o"), "--method", "dagger", "--config", str(bad)])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and "expert_margin must be ≥ 0" in err and "\n" not in err
    for kw in ({"rounds": -1}, {"epochs_per_round": 0}, {"difficulty_min": 0.9, "difficulty_max": 0.5}):
        with pytest.raises(ConfigError):
            DAggerConfig(**kw)  # type: ignore[arg-type]


def test_expert_margin_widens_the_experts_berth() -> None:
    """``expert_margin`` adds to the expert's line clearance and its wall margin; 0 is the plain DAgger expert."""
    from demo_rl.drivers import CarDriverConfig, DroneDriverConfig
    from demo_rl.pretrain.dagger import expert_config

    car, drone = CarDriverConfig(), DroneDriverConfig()
    plain = expert_config("drone")
    assert (plain.clearance, plain.safety_distance) == (drone.clearance, drone.safety_distance)
    assert plain.rejoin_route
    wide = expert_config("drone", 0.4)
    assert wide.clearance == pytest.approx(drone.clearance + 0.4)
    assert wide.safety_distance == pytest.approx(drone.safety_distance + 0.4)
    wide_car = expert_config("car", 0.4)
    assert wide_car.clearance == pytest.approx(car.clearance + 0.4)
    assert wide_car.margin == pytest.approx(car.margin + 0.4)
    assert not wide_car.research_manoeuvres and wide_car.rejoin_route


def test_dagger_data_feeds_the_bc_regulariser(tmp_path: Path) -> None:
    from demo_rl.errors import DemoFileError
    from demo_rl.pretrain.dataset import load_demo_arrays

    obs = np.zeros((5, 22), dtype=np.float32)
    acts = np.full((5, 2), 0.5, dtype=np.float32)
    np.savez_compressed(tmp_path / "d.npz", obs=obs, acts=acts)
    o, a = load_demo_arrays([tmp_path / "d.npz"], "car")
    assert o.shape == (5, 22) and np.array_equal(a, acts)
    with pytest.raises(DemoFileError, match=r"the drone env has \(35,\) and \(2,\)"):
        load_demo_arrays([tmp_path / "d.npz"], "drone")
    np.savez_compressed(tmp_path / "nan.npz", obs=obs, acts=np.full((5, 2), np.nan, dtype=np.float32))
    with pytest.raises(DemoFileError, match="NaN"):
        load_demo_arrays([tmp_path / "nan.npz"], "car")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DemoFileError, match="not a DAgger data file"):
        load_demo_arrays([tmp_path / "junk.npz"], "car")


MODELS = Path(__file__).resolve().parents[2] / "models"
TEACHER = MODELS / "baselines" / "car_ppo.zip"
"""A shipped car model, a 128 × 128 network as the default learner's; the student observes what its card says."""


def test_a_trained_agent_as_expert_is_distilled_from_its_own_labels(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from demo_rl.cli.app import main
    from demo_rl.config import to_dict
    from demo_rl.policies.loader import load_policy, policy_card
    from demo_rl.runinfo import file_sha256

    teacher_path = TEACHER
    card = policy_card(teacher_path)
    assert card is not None
    cfg = tmp_path / "distil.yaml"
    cfg.write_text(
        "ppo: {n_envs: 1, n_steps: 64, batch_size: 64, n_epochs: 2, net_arch: [64, 64]}\nbc: {batch_size: 64}\n"
        "dagger: {rounds: 1, expert_episodes: 2, episodes_per_round: 2, epochs_per_round: 3, validation_maps: 1,"
        " difficulty_min: 0.2, difficulty_max: 0.4, beta_rampdown_rounds: 1}\neval_maps: []\n"
        f"observation: {json.dumps(to_dict(card.observation))}\n"  # the teacher's, from its card (JSON is YAML)
    )
    out = tmp_path / "student"
    args = ["--method", "dagger", "--expert", str(teacher_path), "--config", str(cfg), "--out", str(out)]
    rc = main(["pretrain", *args])
    assert rc == 0, capsys.readouterr().err
    meta = json.loads((out / "meta.json").read_text())
    assert meta["dagger_expert"] == {
        "spec": str(teacher_path),
        "path": str(teacher_path),
        "sha256": file_sha256(teacher_path),
    }
    # Every stored label is the teacher's deterministic action on the stored observation, whoever drove.
    data = np.load(out / "dagger_data.npz")
    teacher = load_policy(teacher_path)
    labels = np.clip(teacher.predict(data["obs"], deterministic=True)[0], -1, 1)
    assert np.allclose(labels, data["acts"], atol=1e-5)
    history = json.loads((out / "metrics.json").read_text())["dagger"]["history"]
    assert history[0]["learner_steps"] == 0 and history[1]["learner_steps"] == history[1]["round_steps"] > 0
    student = load_policy(out / "policy.zip")
    # The student has the run's architecture, not the teacher's.
    assert teacher.card.policy.net_arch == (128, 128) and student.card.policy.net_arch == (64, 64)
    assert student.policy.net_arch == {"pi": [64, 64], "vf": [64, 64]}
    assert student.card.observation == teacher.card.observation
    pred = student.predict(data["obs"], deterministic=True)[0]
    untrained = _policy(teacher.card.observation).predict(data["obs"], deterministic=True)[0]
    assert ((pred - labels) ** 2).mean() < 0.5 * ((untrained - labels) ** 2).mean()


def test_an_ensemble_with_a_clock_labels_a_clock_learner_like_its_vote(tmp_path: Path) -> None:
    from demo_rl.agents.batched import ExactForward
    from demo_rl.envs.car import CarMazeEnv
    from demo_rl.envs.config import ObservationConfig
    from demo_rl.policies.ensemble import PolicyEnsemble, build_ensemble
    from demo_rl.policies.testing import tiny_model
    from demo_rl.pretrain.dagger import make_expert

    clock = ObservationConfig(standstill_time=True, standstill_hold=0.5, standstill_scale=8.0)
    members = [tiny_model(tmp_path / f"m{seed}.zip", "car", observation=clock, seed=seed) for seed in (0, 1)]
    build_ensemble(members, tmp_path / "ensemble.zip")
    env = CarMazeEnv(map="C", observation={"standstill_time": True, "standstill_hold": 0.5, "standstill_scale": 8.0})
    expert = make_expert(DAggerConfig(expert=str(tmp_path / "ensemble.zip")), "car", env)
    vote = PolicyEnsemble.load(tmp_path / "ensemble.zip")
    exact = ExactForward(vote)
    one = [m.predict for m in vote.members]
    obs, _ = env.reset(seed=0)
    expert.reset(env)
    disagreed = False
    for _ in range(30):
        a = expert.act(obs, env)
        assert np.array_equal(a, exact(obs[None])[0])  # the vote, in the evaluator's exact pass
        assert np.allclose(a, vote.predict(obs, deterministic=True)[0], atol=1e-5)  # SB3's float32 vote
        first, second = (p(obs, deterministic=True)[0] for p in one)
        disagreed |= not np.allclose(first, second)
        obs, *_ = env.step(a)
    assert obs.shape == (23,) and disagreed  # the env's clock reached the members, and there was a vote


def _without_card(src: Path, dst: Path) -> Path:
    """A copy of the model zip ``src`` without its model card (as SB3 alone, or an older demo-rl, wrote them)."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if info.filename != "card.json":
                zout.writestr(info, zin.read(info.filename))
    return dst


def test_a_model_expert_that_does_not_fit_is_a_one_line_error_before_any_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from demo_rl.cli.app import main
    from demo_rl.envs.config import ObservationConfig
    from demo_rl.policies.testing import tiny_model

    blind = tiny_model(tmp_path / "blind.zip", "car", observation=ObservationConfig(lidar=False))
    cases = [
        (["--expert", str(MODELS / "drone.zip")], "models/drone.zip: a drone model cannot drive the car"),
        (["--expert", str(blind)], "the model observes no lidar, this run gives lidar"),
        (["--expert", str(_without_card(blind, tmp_path / "uncarded.zip"))], "no card.json model card"),
        (["--expert", str(tmp_path / "missing.zip")], "no such model file"),
        (["--expert", str(TEACHER), "--method", "bc"], "--expert is the labelling expert of --method dagger"),
        (["--expert", "heuristc"], "unknown agent 'heuristc'"),
    ]
    for extra, message in cases:
        out = tmp_path / "never"
        args = ["pretrain", "--out", str(out), *extra]
        if "--method" not in extra:
            args += ["--method", "dagger"]
        rc = main(args)
        err = capsys.readouterr().err.strip()
        assert rc == 1 and message in err and "\n" not in err, (extra, err)
        assert not out.exists()
    with pytest.raises(ConfigError, match="setting of the heuristic expert"):
        DAggerConfig(expert=str(TEACHER), expert_margin=0.4)
    with pytest.raises(ConfigError, match="empty"):
        DAggerConfig(expert=" ")
    with pytest.raises(ConfigError, match="never quantised"):
        DAggerConfig(expert="heuristic-quantised")
