"""Policy ensembles: the vote, the zip format, evaluation through load_agent, and bad input."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th

from demo_rl.agents import ModelAgent, load_agent
from demo_rl.cli.app import main
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.config import ObservationConfig
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.errors import ConfigError, ModelError
from demo_rl.policies.ensemble import MANIFEST, PolicyEnsemble, build_ensemble, is_ensemble_file
from demo_rl.policies.loader import LoadedPolicy, load_policy
from demo_rl.policies.ppo import PPOConfig
from demo_rl.policies.testing import tiny_model

MIX = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=1, net_arch=(32,), action_head="mixture")
GAUSS = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=1, net_arch=(32,))
CLOCK = ObservationConfig(standstill_time=True, standstill_hold=0.5, standstill_scale=8.0)


def _saved(
    tmp_path: Path, ppo: PPOConfig, seeds: range, vehicle: str = "car", observation: ObservationConfig | None = None
) -> list[Path]:
    return [
        tiny_model(tmp_path / f"{vehicle}{s}.zip", vehicle, observation=observation, ppo=ppo, seed=s) for s in seeds
    ]


def _members(tmp_path: Path, ppo: PPOConfig, seeds: range) -> list[LoadedPolicy]:
    return [load_policy(p) for p in _saved(tmp_path, ppo, seeds)]


def _obs(n: int, dim: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, size=(n, dim)).astype(np.float32)


@pytest.mark.parametrize("ppo", [MIX, GAUSS], ids=["mixture", "gaussian"])
def test_the_vote_takes_the_proposal_the_members_find_most_likely(ppo: PPOConfig, tmp_path: Path) -> None:
    members = _members(tmp_path, ppo, range(3))
    ensemble = PolicyEnsemble(members)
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


def test_single_observations_keep_their_shape_and_sampling_votes_too(tmp_path: Path) -> None:
    members = _members(tmp_path, MIX, range(2))
    obs = _obs(5, members[0].observation_space.shape[0])
    one, _ = PolicyEnsemble(members).predict(obs[0])
    assert one.shape == (2,) and np.all(np.abs(one) <= 1)
    sampled, _ = PolicyEnsemble(members).predict(obs, deterministic=False)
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
    build_ensemble(_saved(tmp_path, MIX, range(2), observation=CLOCK), out)
    env = CarMazeEnv(map="C")  # no clock of its own: the agent counts it with the members' settings
    agent = load_agent(str(out), "car", env)
    assert isinstance(agent, ModelAgent) and isinstance(agent.model, PolicyEnsemble)
    assert agent.clock_settings == (0.5, 8.0)
    assert agent.model.card.observation == CLOCK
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
    assert "2 members that vote" in capsys.readouterr().out
    assert main(["evaluate", "--agent", str(out), "--vehicle", "car", "--maps", "D", "--quiet"]) == 0
    assert "ens" in capsys.readouterr().out


def test_bad_ensembles_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plain = _saved(tmp_path, MIX, range(2))
    (clocked,) = _saved(tmp_path / "c", MIX, range(5, 6), observation=CLOCK)
    other = ObservationConfig(standstill_time=True, standstill_hold=0.5)
    (other_clock,) = _saved(tmp_path / "o", MIX, range(6, 7), observation=other)
    (drone,) = _saved(tmp_path, MIX, range(7, 8), vehicle="drone")
    out = tmp_path / "out.zip"
    cases = [
        ([str(plain[0])], "at least 2 members"),
        ([str(plain[0]), str(drone)], "members must share vehicle, observation and spaces"),
        ([str(plain[0]), str(clocked)], "members must share vehicle, observation and spaces"),
        ([str(clocked), str(other_clock)], "standstill clock (hold 0.5 s, scale 4 s)"),
        ([str(plain[0]), str(tmp_path / "missing.zip")], "no such model file or run folder"),
        ([str(plain[0]), str(tmp_path / "c")], "no policy.zip or model.zip in this run folder"),
    ]
    for args, message in cases:
        assert main(["ensemble", *args, "--out", str(out)]) == 1
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (args, err)
        assert not out.exists()
    assert main(["ensemble", *map(str, plain), "--rule", "mean", "--out", str(out)]) != 0  # one rule: the vote
    capsys.readouterr()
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
    with pytest.raises(ModelError, match=r"lists 'gone\.zip', which is not in the zip"):
        load_agent(str(broken), "car", env)
    with zipfile.ZipFile(broken, "w") as dst:
        dst.writestr(MANIFEST, "{not json")
    with pytest.raises(ModelError, match=r"ensemble\.json is not valid JSON"):
        load_agent(str(broken), "car", env)
    with zipfile.ZipFile(broken, "w") as dst:
        manifest = {"format": "demo-rl-ensemble", "version": 1, "rule": "vote", "members": ["a", "b"]}
        dst.writestr(MANIFEST, json.dumps(manifest))
        dst.writestr("a", b"not a zip")
        dst.writestr("b", b"not a zip")
    with pytest.raises(ModelError, match="not a model zip"):
        load_agent(str(broken), "car", env)
    with pytest.raises(ModelError, match="a car model cannot drive the drone"):
        load_agent(str(good), "drone", DroneMazeEnv(map="C"))
    env.close()
    from demo_rl.finetune.config import FinetuneConfig
    from demo_rl.finetune.init import read_init

    with pytest.raises(ModelError, match="cannot be fine-tuned"):
        read_init(good, FinetuneConfig())
