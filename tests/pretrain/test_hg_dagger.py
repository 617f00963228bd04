"""HG-DAgger: the shipped car policy trained on scripted corrections changes where the person drove."""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from demo_rl.agents import load_agent
from demo_rl.cli.app import main
from demo_rl.data import DemoMetadata, DemoWriter
from demo_rl.envs.registration import ENV_IDS
from demo_rl.keymap import KEY_NAMES, key_state_vector
from demo_rl.pretrain.hg_dagger import label_mask
from demo_rl.pretrain.testing import write_scripted_demos

REPO = Path(__file__).resolve().parents[2]
CAR = REPO / "models" / "car.zip"
DRONE = REPO / "models" / "drone.zip"
BRAKE, WAIT, AFTER = (40, 70), 20, 30
"""The person brakes (S) over steps 40-69, lets go and waits 20 steps for the hand-back, the agent drives 30."""


def write_corrections(path: Path, *, with_interventions: bool = True) -> Path:
    """One episode on map A: models/car.zip drives, the scripted person brakes mid-episode."""
    env = gymnasium.make(ENV_IDS["car"], map="A")
    agent = load_agent(str(CAR), "car", env)
    meta = DemoMetadata.for_env(env, key_names=KEY_NAMES, assisted=True)
    obs, _ = env.reset(seed=0)
    agent.reset(env)
    end = BRAKE[1] + WAIT + AFTER
    with DemoWriter(path, meta) as w:
        w.begin_episode(obs, map_spec="A", driver="assist:car", seed=0)
        for t in range(end):
            proposal = np.clip(agent.act(obs, env), -1, 1)
            person = with_interventions and BRAKE[0] <= t < BRAKE[1] + WAIT
            keys = {"KeyS"} if person and t < BRAKE[1] else set()
            action = np.array([-1.0 if keys else 0.0, 0.0], np.float32) if person else proposal
            obs, reward, terminated, truncated, _ = env.step(action)
            w.add_step(
                action, obs, reward, terminated, truncated, keys=key_state_vector(keys), intervention=person,
                agent_action=proposal,
            )  # fmt: skip
        w.end_episode(success=False, truncate=True)
    env.close()
    return path


@pytest.fixture(scope="module")
def corrections(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_corrections(tmp_path_factory.mktemp("hg") / "assist.h5")


def test_the_labels_leave_out_the_hand_back_wait() -> None:
    flags = np.array([0, 1, 1, 1, 1, 0, 1, 1, 0])
    keys = np.array([0, 1, 0, 1, 0, 0, 1, 0, 0])[:, None]
    assert label_mask(flags, keys, keep_handback_wait=False).astype(int).tolist() == [0, 1, 1, 1, 0, 0, 1, 0, 0]
    assert label_mask(flags, keys, keep_handback_wait=True).tolist() == flags.astype(bool).tolist()


def test_hg_dagger_changes_the_policy_where_the_person_drove(
    corrections: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from demo_rl.policies.loader import load_policy

    original = write_scripted_demos(tmp_path / "orig.h5", "car", episodes=1)
    config = tmp_path / "hg.yaml"
    config.write_text("eval_maps: []\nhg_dagger: {epochs: 40}\n", encoding="utf-8")
    out = tmp_path / "run"
    code = main(
        ["pretrain", "--method", "hg-dagger", "--init", str(CAR), "--demos", str(corrections), "--original-demos",
         str(original), "--out", str(out), "--config", str(config), "--no-progress"]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    assert "HG-DAgger: 30 labelled steps of 1 file(s)" in capsys.readouterr().out
    meta = json.loads((out / "meta.json").read_text())
    assert meta["method"] == "hg-dagger" and meta["init"]["path"] == str(CAR)
    (f,) = meta["demo_files"]
    assert f["path"] == str(corrections) and len(f["sha256"]) == 64
    assert (f["intervention_steps"], f["labelled_steps"]) == (BRAKE[1] - BRAKE[0] + WAIT, BRAKE[1] - BRAKE[0])
    assert meta["intervention_steps"] == 50 and meta["labelled_steps"] == 30 and meta["original_steps"] > 0
    metrics = json.loads((out / "metrics.json").read_text())["hg_dagger"]
    mse = metrics["label_action_mse"]
    assert mse["after"] < 0.3 * mse["before"], mse

    # The saved policy (with its card) now brakes on the states where the person braked; the init did not.
    init, new = load_policy(CAR), load_policy(out / "policy.zip")
    assert new.card.observation == init.card.observation and new.card.recipe["method"] == "hg-dagger"
    data = np.load(out / "hg_dagger_data.npz")
    braked = data["obs"][:30]
    np.testing.assert_array_equal(data["acts"][:30], np.tile([-1.0, 0.0], (30, 1)))
    before, _ = init.predict(braked, deterministic=True)
    after, _ = new.predict(braked, deterministic=True)
    print(f"throttle on the corrected states: {before[:, 0].mean():.2f} -> {after[:, 0].mean():.2f}", mse)
    assert before[:, 0].mean() > 0.0 and after[:, 0].mean() < -0.5, (before[:, 0].mean(), after[:, 0].mean())
    assert np.allclose(new.policy.log_std.detach().numpy(), init.policy.log_std.detach().numpy())


def test_bad_input_is_one_line(corrections: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plain = write_scripted_demos(tmp_path / "plain.h5", "car", episodes=1)
    untouched = write_corrections(tmp_path / "untouched.h5", with_interventions=False)
    corrupt = tmp_path / "corrupt.zip"
    with zipfile.ZipFile(corrupt, "w") as zf:
        zf.writestr("card.json", "[]")
    base = ["pretrain", "--method", "hg-dagger", "--no-progress"]
    cases = [
        (["--init", str(CAR), "--demos", str(plain)], "has no interventions"),
        (["--init", str(CAR), "--demos", str(untouched)], "holds no intervention step"),
        (["--init", str(DRONE), "--demos", str(corrections)], "drone"),
        (["--init", str(corrupt), "--demos", str(corrections)], "corrupt.zip"),
        (["--demos", str(corrections)], "needs the policy to correct (--init MODEL)"),
        (["--init", str(CAR)], "needs assisted demo files"),
    ]
    for i, (args, needle) in enumerate(cases):
        assert main([*base, *args, "--out", str(tmp_path / f"run{i}")]) == 1, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and needle in err[0], (args, err)
        assert not (tmp_path / f"run{i}" / "policy.zip").exists()
    assert main(["pretrain", "--method", "bc", "--init", str(CAR), "--demos", str(plain), "--out", str(tmp_path)]) == 1
    assert "--init is the policy --method hg-dagger starts from" in capsys.readouterr().err


def write_takeover(path: Path, person: Callable[[np.ndarray], np.ndarray], steps: tuple[int, int] = (10, 90)) -> Path:
    """One episode on map C: models/car.zip drives, the person holds W and D over ``steps`` and applies
    ``person(proposal)``."""
    env = gymnasium.make(ENV_IDS["car"], map="C")
    agent = load_agent(str(CAR), "car", env)
    meta = DemoMetadata.for_env(env, key_names=KEY_NAMES, assisted=True)
    obs, _ = env.reset(seed=0)
    agent.reset(env)
    with DemoWriter(path, meta) as w:
        w.begin_episode(obs, map_spec="C", driver="assist:car", seed=0)
        for t in range(steps[1] + 20):
            proposal = np.clip(agent.act(obs, env), -1, 1).astype(np.float32)
            drives = steps[0] <= t < steps[1]
            action = person(proposal) if drives else proposal
            obs, reward, terminated, truncated, _ = env.step(action)
            keys = key_state_vector({"KeyW", "KeyD"} if drives else set())
            w.add_step(
                action, obs, reward, terminated, truncated, keys=keys, intervention=drives, agent_action=proposal
            )
            if terminated or truncated:
                break
        w.end_episode(success=False, truncate=True)
    env.close()
    return path


@pytest.mark.parametrize("good", [False, True])
def test_hg_dagger_validates_beside_its_init_and_warns_when_worse(
    good: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Bad corrections: full throttle and full lock, into the wall; good ones: what the policy proposed anyway.
    into_the_wall = np.array([1.0, 1.0], np.float32)
    demos = write_takeover(tmp_path / "fix.h5", (lambda p: p) if good else (lambda p: into_the_wall))
    config = tmp_path / "hg.yaml"
    config.write_text("eval_maps: [C]\nhg_dagger: {epochs: 30}\n", encoding="utf-8")
    out = tmp_path / "run"
    args = ["pretrain", "--method", "hg-dagger", "--init", str(CAR), "--demos", str(demos), "--out", str(out)]
    assert main([*args, "--config", str(config), "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    metrics = json.loads((out / "metrics.json").read_text())
    init_row = metrics["init_validation_maps"]["episodes"][0]
    assert init_row["map"] == "C" and init_row["success"]  # the shipped car finishes C
    side = next(line for line in lines if line.startswith("validation maps (this policy | --init): "))
    result_row = metrics["validation_maps"]["episodes"][0]
    shown = f"{result_row['time_s']:.1f} s" if result_row["success"] else "DNF"
    assert side.endswith(f"C {shown} | {init_row['time_s']:.1f} s"), side
    warnings = [line for line in lines if line.startswith("warning: the trained policy is worse than --init")]
    assert metrics["against_init"]["regressed"] is (not good)
    if good:
        assert warnings == [] and result_row["success"]
        assert metrics["against_init"]["time_ratio_both_finished"] <= 1.05
    else:
        assert not result_row["success"]
        assert warnings == [
            f"warning: the trained policy is worse than --init {CAR} on the validation maps: it finishes 0 of 1 "
            "validation maps, the --init policy 1 (metrics.json: validation_maps, init_validation_maps)"
        ]
