"""Residual policies: the heuristic drives, the policy's action corrects it (demo_rl.policies.residual)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch as th

from demo_rl.agents import ModelAgent, ResidualAgent, load_agent, model_agent
from demo_rl.agents.evaluator import run_episode
from demo_rl.drivers import make_driver
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.config import TRAINING_OBSERVATION
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.errors import ConfigError, InvalidAction, ModelError
from demo_rl.finetune.config import FinetuneConfig, GAILRewardConfig, PPOConfig, RegulariserConfig
from demo_rl.finetune.curriculum import Completion, Curriculum, Lesson
from demo_rl.finetune.train import finetune
from demo_rl.policies.loader import load_policy
from demo_rl.policies.residual import ResidualConfig, ResidualWrapper, combine
from demo_rl.policies.testing import tiny_model

TINY = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(16, 16), log_std_init=-2.0)
ON = ResidualConfig(base="heuristic", scale=0.5)


def _cur() -> Curriculum:
    return Curriculum(lessons=(Lesson("a", 0.3, completion=Completion(threshold=0.5, min_lesson_length=1)),))


def _train(out: Path, steps: int = 256, init: Path | None = None, **kw: object) -> Path:
    fields = {"steps": steps, "seed": 1, "ppo": TINY, "checkpoint_every": 128, "residual": ON, **kw}
    cfg = FinetuneConfig(**fields)  # type: ignore[arg-type]
    return finetune(cfg, _cur(), out, init=init, progress_bar=False, echo=lambda s: None)


@pytest.fixture(scope="module")
def residual_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _train(tmp_path_factory.mktemp("residual") / "run")


def _zero_correction(path: Path, tmp: Path, bias: tuple[float, float] = (0.0, 0.0)) -> Path:
    """A copy of the residual model at ``path`` whose deterministic correction is ``bias`` everywhere."""
    import io
    import zipfile

    policy = load_policy(path).policy
    with th.no_grad():
        policy.action_net.weight.zero_()
        policy.action_net.bias.copy_(th.tensor(bias))
    out = tmp / f"bias_{bias[0]}_{bias[1]}.zip"
    buf = io.BytesIO()
    th.save(policy.state_dict(), buf)
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, buf.getvalue() if info.filename == "policy.pth" else src.read(info.filename))
    return out


def test_config_checks() -> None:
    assert not ResidualConfig().enabled and ON.enabled
    for bad in (0.0, -0.1, 2.5, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match=r"residual\.scale"):
            ResidualConfig(base="heuristic", scale=bad)
    with pytest.raises(ConfigError, match=r"residual\.base"):
        ResidualConfig(base="pilot")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="gail_reward"):
        FinetuneConfig(residual=ON, gail_reward=GAILRewardConfig(strength=0.5))
    with pytest.raises(ConfigError, match=r"regulariser\.kind = bc"):
        FinetuneConfig(residual=ON, regulariser=RegulariserConfig(kind="bc"))
    from demo_rl.config import from_dict

    with pytest.raises(ConfigError, match="bogus"):
        from_dict(FinetuneConfig, {"residual": {"base": "heuristic", "bogus": 1}}, where="cfg.yaml")


def test_combine_adds_the_scaled_clipped_correction() -> None:
    base = np.array([0.9, -0.2], dtype=np.float32)
    np.testing.assert_allclose(combine(base, np.array([0.1, 0.4]), 0.5), [0.95, 0.0], atol=1e-6)
    np.testing.assert_allclose(combine(base, np.array([5.0, -5.0]), 0.5), [1.0, -0.7], atol=1e-6)  # both clipped
    assert np.isnan(combine(base, np.array([np.nan, 0.0]), 0.5)[0])


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_zero_correction_drives_exactly_as_the_heuristic(cls: type) -> None:
    env = cls(map="D")
    plain = run_episode(make_driver("heuristic", env.vehicle, env), env, seed=0)
    wrapped = ResidualWrapper(cls(map="D"), ON)
    assert wrapped.observation_space.shape == (env.observation_space.shape[0] + 2,)
    obs, _ = wrapped.reset(seed=0)
    steps, done, info = 0, False, {}
    twin = cls(map="D")  # the heuristic driving its own copy tells what the base action must be at every step
    twin_obs, _ = twin.reset(seed=0)
    driver = make_driver("heuristic", env.vehicle, twin)
    driver.reset(twin)
    while not done:
        np.testing.assert_array_equal(obs[-2:], driver.act(twin_obs, twin))
        obs, _, te, tr, info = wrapped.step(np.zeros(2, dtype=np.float32))
        twin_obs, *_ = twin.step(info["base_action"])
        steps += 1
        done = te or tr
    assert info["success"] and steps == plain.steps and info["time_s"] == plain.info["time_s"]
    with pytest.raises(InvalidAction):
        wrapped.reset(seed=0)
        wrapped.step(np.array([np.nan, 0.0], dtype=np.float32))


def test_finetune_cards_the_model_and_evaluation_drives_it_with_the_driver(residual_zip: Path, tmp_path: Path) -> None:
    import json
    import zipfile

    model = load_policy(residual_zip)
    assert model.card.residual == ON
    with zipfile.ZipFile(residual_zip) as zf:
        assert json.loads(zf.read("card.json"))["residual"] == {"base": "heuristic", "scale": 0.5}
    # 22 car observations + the standstill clock (fine-tuning's default) + the base action
    assert model.observation_space.shape == (25,)
    env = CarMazeEnv(map="D")  # the paper's observation: the agent keeps the clock, before the base action
    agent = load_agent(str(residual_zip), "car", env)
    assert isinstance(agent, ResidualAgent) and isinstance(model_agent(model), ResidualAgent)
    driven = run_episode(agent, env, seed=0)
    assert driven.info["success"]
    # The clock the agent keeps is the one an env with the clock gives: the same episode, step for step.
    env_clock = CarMazeEnv(map="D", observation=TRAINING_OBSERVATION)
    with_clock = run_episode(load_agent(str(residual_zip), "car", env_clock), env_clock, seed=0)
    assert with_clock.steps == driven.steps and np.array_equal(with_clock.positions, driven.positions)
    heuristic = run_episode(make_driver("heuristic", "car", env), env, seed=0)
    zero = run_episode(load_agent(str(_zero_correction(residual_zip, tmp_path)), "car", env), env, seed=0)
    assert zero.steps == heuristic.steps and np.array_equal(zero.positions, heuristic.positions)
    # a correction of -1 on the throttle (scale 0.5) holds the car back: slower than the heuristic
    slow = run_episode(load_agent(str(_zero_correction(residual_zip, tmp_path, (-1.0, 0.0))), "car", env), env, 0)
    assert slow.steps > heuristic.steps
    with pytest.raises(ModelError, match="a car model cannot drive the drone"):
        load_agent(str(residual_zip), "drone", DroneMazeEnv(map="D"))


def test_init_must_match_the_residual_setting(residual_zip: Path, tmp_path: Path) -> None:
    plain = tiny_model(tmp_path / "plain.zip", "car", ppo=TINY, observation=TRAINING_OBSERVATION)
    with pytest.raises(ModelError, match="the model is an ordinary policy, this run trains a residual"):
        _train(tmp_path / "a", init=plain)
    cfg = FinetuneConfig(steps=128, ppo=TINY, checkpoint_every=128)
    with pytest.raises(ModelError, match=r"a residual of the heuristic driver at scale 0\.5, this run trains an"):
        finetune(cfg, _cur(), tmp_path / "b", init=residual_zip, progress_bar=False, echo=lambda s: None)
    other = FinetuneConfig(steps=128, ppo=TINY, checkpoint_every=128, residual=ResidualConfig("heuristic", 0.25))
    with pytest.raises(ModelError, match=r"at scale 0\.5, this run trains a residual .* at scale 0\.25"):
        finetune(other, _cur(), tmp_path / "c", init=residual_zip, progress_bar=False, echo=lambda s: None)
    assert not any((tmp_path / n).exists() for n in "abc")  # no run folder for a refused --init
    final = _train(tmp_path / "d", init=residual_zip)  # a residual policy continues as one
    assert load_policy(final).card.residual == ON


def test_resumed_residual_run_continues(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _train(out, steps=128)
    cfg = FinetuneConfig(steps=256, seed=1, ppo=TINY, checkpoint_every=128, residual=ON)
    finetune(cfg, _cur(), out, resume=True, steps=256, progress_bar=False, echo=lambda s: None)
    card = load_policy(out / "model.zip").card
    assert card.recipe["steps"] == 256 and card.residual == ON


def test_kl_pull_without_init_is_toward_the_fresh_policy_and_survives_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from demo_rl.finetune.config import RegulariserConfig as Reg
    from demo_rl.finetune.curriculum import CurriculumTracker
    from demo_rl.finetune.train import build_model
    from demo_rl.finetune.vec import LeanDummyVecEnv, make_env_fns

    kl = Reg(kind="kl", strength=1.0, fade_steps=10**9)
    cfg = FinetuneConfig(steps=128, seed=1, ppo=TINY, checkpoint_every=128, residual=ON, regulariser=kl)
    venv = LeanDummyVecEnv(make_env_fns("car", 2, CurriculumTracker(_cur()), 1, cfg.train_env_options(), ON))
    fresh = build_model(cfg, venv, tmp_path / "x", None, None)
    ref = fresh._reference_policy.state_dict()
    for k, v in fresh.policy.state_dict().items():
        assert th.equal(v, ref[k]), k  # the reference is the fresh policy (a correction of about 0)
    out = tmp_path / "run"
    finetune(cfg, _cur(), out, progress_bar=False, echo=lambda s: None)
    trained = load_policy(out / "model.zip").policy.state_dict()
    assert any(not th.equal(v, ref[k]) for k, v in trained.items())  # it trained away from the reference
    import dataclasses

    from demo_rl.finetune.ppo import DemoPPO

    seen: list[dict[str, th.Tensor]] = []
    orig = DemoPPO.learn

    def spy(self: DemoPPO, *a: object, **kw: object) -> object:
        seen.append({k: v.clone() for k, v in self._reference_policy.state_dict().items()})
        return orig(self, *a, **kw)

    monkeypatch.setattr(DemoPPO, "learn", spy)
    finetune(dataclasses.replace(cfg, steps=256), _cur(), out, resume=True, steps=256, progress_bar=False, echo=print)
    assert seen and all(th.equal(v, ref[k]) for k, v in seen[0].items())  # resumed with the same reference
    with pytest.raises(ConfigError, match="needs a pretrained policy"):
        finetune(FinetuneConfig(steps=128, ppo=TINY, regulariser=kl), _cur(), tmp_path / "y", progress_bar=False)


def test_ensembles_of_residual_members(residual_zip: Path, tmp_path: Path) -> None:
    from demo_rl.policies.ensemble import build_ensemble

    other = _train(tmp_path / "other", seed=2)
    ens = tmp_path / "ens.zip"
    build_ensemble([residual_zip, other], ens)
    env = CarMazeEnv(map="D")
    agent = load_agent(str(ens), "car", env)
    assert isinstance(agent, ResidualAgent) and run_episode(agent, env, seed=0).info["success"]
    plain = tiny_model(tmp_path / "plain.zip", "car", ppo=TINY)
    with pytest.raises(ModelError, match="members must share"):
        build_ensemble([residual_zip, plain], tmp_path / "bad.zip")
    assert isinstance(model_agent(load_policy(plain)), ModelAgent)
    assert isinstance(model_agent(load_policy(plain), ON), ResidualAgent)  # a model in training: its config says


def test_cli_evaluates_a_residual_model(residual_zip: Path, tmp_path: Path) -> None:
    from demo_rl.cli.app import main

    assert (
        main(
            [
                "evaluate",
                "--agent",
                str(residual_zip),
                "--vehicle",
                "car",
                "--maps",
                "D",
                "--json",
                str(tmp_path / "e.json"),
                "--quiet",
            ]
        )
        == 0
    )
    assert (tmp_path / "e.json").exists()
    assert main(["evaluate", "--agent", str(residual_zip), "--vehicle", "drone", "--maps", "D"]) == 1
