"""Policy ensembles: the vote and mean rules, the zip format, evaluation through load_agent, and bad input."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv

from demo_rl.cli.app import main
from demo_rl.policies.ensemble import MANIFEST, PolicyEnsemble, build_ensemble, is_ensemble_file
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.envs.rollout import ModelAgent
from demo_rl.errors import ConfigError, ModelError
from demo_rl.evaluate.agents import load_agent
from demo_rl.finetune.config import PPOConfig
from demo_rl.policies.ppo import make_ppo, standstill_clock, tag_observation

MIX = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=1, net_arch=(32,), action_head="mixture")
GAUSS = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=1, net_arch=(32,))
CLOCK = {"standstill_time": True, "standstill_hold": 0.5, "standstill_scale": 8.0}


def _model(ppo: PPOConfig, seed: int, env_cls: type = CarMazeEnv, **options: object):  # type: ignore[no-untyped-def]
    model = make_ppo(ppo, DummyVecEnv([lambda: env_cls(map="C", **options)]), seed)
    tag_observation(model, dict(options))
    return model


def _saved(tmp_path: Path, ppo: PPOConfig, seeds: range, **options: object) -> list[Path]:
    paths = []
    for s in seeds:
        p = tmp_path / f"m{s}.zip"
        _model(ppo, s, **options).save(p)
        paths.append(p)
    return paths


def _obs(n: int, dim: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, size=(n, dim)).astype(np.float32)


@pytest.mark.parametrize("ppo", [MIX, GAUSS], ids=["mixture", "gaussian"])
def test_the_vote_takes_the_proposal_the_members_find_most_likely(ppo: PPOConfig) -> None:
    members = [_model(ppo, s) for s in range(3)]
    ensemble = PolicyEnsemble(members, "vote")
    obs = _obs(40, members[0].observation_space.shape[0])
    actions, _ = ensemble.predict(obs)
    x = th.as_tensor(obs)
    with th.no_grad():
        modes = [m.policy.get_distribution(x).mode() for m in members]
        for b in range(len(obs)):  # one row at a time, each member's distribution of that row alone
            dists = [m.policy.get_distribution(x[b : b + 1]) for m in members]
            scores = [sum(float(d.log_prob(mode[b : b + 1])) for d in dists) for mode in modes]
            best = modes[int(np.argmax(scores))][b].numpy()
            assert np.allclose(actions[b], np.clip(best, -1, 1), atol=1e-6)
    # Each action is one member's own proposal, and not always the same member's.
    gaps = [[np.abs(actions[b] - np.clip(m[b].numpy(), -1, 1)).sum() for m in modes] for b in range(40)]
    chosen = {int(np.argmin(g)) for g in gaps}
    assert len(chosen) > 1


def test_the_mean_rule_averages_and_single_observations_keep_their_shape() -> None:
    members = [_model(MIX, s) for s in range(2)]
    obs = _obs(5, members[0].observation_space.shape[0])
    mean, _ = PolicyEnsemble(members, "mean").predict(obs)
    expected = np.mean([m.predict(obs, deterministic=True)[0] for m in members], axis=0)
    # SB3 clips each member's action before we average; the ensemble averages, then clips: equal inside the box.
    inside = np.all(np.abs(expected) < 1, axis=1)
    assert np.allclose(mean[inside], expected[inside], atol=1e-6)
    one, _ = PolicyEnsemble(members, "vote").predict(obs[0])
    assert one.shape == (2,) and np.all(np.abs(one) <= 1)
    sampled, _ = PolicyEnsemble(members, "vote").predict(obs, deterministic=False)
    assert sampled.shape == (5, 2)


def test_an_ensemble_zip_holds_its_members_byte_for_byte_and_acts_as_built(tmp_path: Path) -> None:
    paths = _saved(tmp_path, MIX, range(3))
    out = tmp_path / "ens.zip"
    built = build_ensemble(paths, out)
    assert is_ensemble_file(out) and not is_ensemble_file(paths[0])
    with zipfile.ZipFile(out) as zf:
        manifest = json.loads(zf.read(MANIFEST))
        assert manifest["rule"] == "vote" and manifest["sources"] == [str(p) for p in paths]
        for name, p in zip(manifest["members"], paths, strict=True):
            assert zf.read(name) == p.read_bytes()
    loaded = PolicyEnsemble.load(out)
    obs = _obs(20, built.observation_space.shape[0])
    assert np.array_equal(loaded.predict(obs)[0], built.predict(obs)[0])


def test_load_agent_evaluates_an_ensemble_and_gives_it_its_clock(tmp_path: Path) -> None:
    out = tmp_path / "clock.zip"
    build_ensemble(_saved(tmp_path, MIX, range(2), **CLOCK), out)
    env = CarMazeEnv(map="C")  # no clock of its own: the agent counts it with the members' settings
    agent = load_agent(str(out), "car", env)
    assert isinstance(agent, ModelAgent) and isinstance(agent.model, PolicyEnsemble)
    assert agent.standstill_time and (agent.standstill_hold, agent.standstill_scale) == (0.5, 8.0)
    assert standstill_clock(agent.model) == {"standstill_hold": 0.5, "standstill_scale": 8.0}
    obs, _ = env.reset(seed=0)
    agent.reset(env)
    for _ in range(5):
        obs, *_ = env.step(agent.act(obs, env))
    env.close()


def test_evaluate_cli_runs_an_ensemble(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ens.zip"
    first, second = _saved(tmp_path, GAUSS, range(2))
    run = tmp_path / "run"  # a run folder stands for its policy.zip
    run.mkdir()
    second.rename(run / "policy.zip")
    assert main(["ensemble", str(first), str(run), "--out", str(out)]) == 0
    assert "2 members, rule vote" in capsys.readouterr().out
    assert main(["evaluate", "--agent", str(out), "--vehicle", "car", "--maps", "D", "--quiet"]) == 0
    assert "ens" in capsys.readouterr().out


def test_bad_ensembles_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plain = _saved(tmp_path, MIX, range(2))
    clocked = tmp_path / "clocked.zip"
    _model(MIX, 5, **CLOCK).save(clocked)
    other_clock = tmp_path / "other_clock.zip"
    _model(MIX, 6, **{**CLOCK, "standstill_scale": 4.0}).save(other_clock)
    drone = tmp_path / "drone.zip"
    _model(MIX, 7, DroneMazeEnv).save(drone)
    out = tmp_path / "out.zip"
    cases = [
        ([str(plain[0])], "at least 2 members"),
        ([str(plain[0]), str(drone)], "members must share a layout"),
        ([str(plain[0]), str(clocked)], "members must share a layout"),
        ([str(clocked), str(other_clock)], "standstill clock (hold 0.5 s, scale 4 s) differs"),
        ([str(plain[0]), str(tmp_path / "missing.zip")], "no such policy file or run folder"),
        ([str(plain[0]), str(tmp_path)], "no policy.zip or model.zip in this run folder"),
        ([*map(str, plain), "--rule", "median"], "unknown ensemble rule 'median'"),
    ]
    for args, message in cases:
        assert main(["ensemble", *args, "--out", str(out)]) == 1
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (args, err)
        assert not out.exists()
    build_ensemble(plain, out)
    assert main(["ensemble", str(out), str(plain[0]), "--out", str(tmp_path / "o2.zip")]) == 1
    assert "is an ensemble itself" in capsys.readouterr().err
    assert main(["ensemble", *map(str, plain), "--out", str(out)]) == 1
    assert "exists (pass --force" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="one of the members"):
        build_ensemble([plain[0], out], out)


def test_a_broken_ensemble_zip_is_a_model_error_and_cannot_be_fine_tuned(tmp_path: Path) -> None:
    good = tmp_path / "good.zip"
    build_ensemble(_saved(tmp_path, MIX, range(2)), good)
    broken = tmp_path / "broken.zip"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(broken, "w") as dst:
        dst.writestr(MANIFEST, json.dumps({**json.loads(src.read(MANIFEST)), "members": ["member_0.zip", "gone.zip"]}))
        dst.writestr("member_0.zip", src.read("member_0.zip"))
    env = CarMazeEnv(map="C")
    with pytest.raises(ModelError, match="cannot read the ensemble"):
        load_agent(str(broken), "car", env)
    with zipfile.ZipFile(broken, "w") as dst:
        dst.writestr(MANIFEST, "{not json")
    with pytest.raises(ModelError, match=r"no readable ensemble\.json"):
        load_agent(str(broken), "car", env)
    with zipfile.ZipFile(broken, "w") as dst:
        manifest = {"format": "demo-rl-ensemble", "version": 1, "rule": "vote", "members": ["a"]}
        dst.writestr(MANIFEST, json.dumps(manifest))
        dst.writestr("a", b"not a zip")
    with pytest.raises(ModelError, match="cannot load the member as PPO"):
        load_agent(str(broken), "car", env)
    with pytest.raises(ModelError, match="the drone env gives"):
        load_agent(str(good), "drone", DroneMazeEnv(map="C"))
    env.close()
    from demo_rl.finetune.train import load_pretrained_policy

    with pytest.raises(ModelError, match="cannot be fine-tuned"):
        load_pretrained_policy(_model(MIX, 0), good)
