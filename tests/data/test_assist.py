"""Assisted driving in demo files (schema 2): interventions and agent actions per step, counts, compatibility."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from demo_rl.cli.app import main
from demo_rl.data import DemoWriter, load_demos, validate
from demo_rl.data import schema as schema_module
from demo_rl.data.assist import count_interventions, flag_runs
from demo_rl.data.schema import DemoMetadata
from demo_rl.data.testing import synthetic_metadata, write_synthetic_demos
from demo_rl.errors import DemoFileError


def assisted_meta() -> DemoMetadata:
    return dataclasses.replace(synthetic_metadata(), assisted=True, schema_version=0)


def write_assisted(path: Path, flags: list[int], seed: int = 0) -> dict[str, np.ndarray]:
    """One assisted episode: the applied action is the person's ([-1, 0]) where ``flags`` is 1, else the agent's."""
    rng = np.random.default_rng(seed)
    steps = len(flags)
    obs = rng.normal(size=(steps + 1, 22)).astype(np.float32)
    agent = rng.uniform(-1, 1, size=(steps, 2)).astype(np.float32)
    applied = np.where(np.asarray(flags)[:, None] == 1, np.array([-1.0, 0.0], np.float32), agent)
    with DemoWriter(path, assisted_meta()) as w:
        w.begin_episode(obs[0], map_spec="A", driver="assist:car")
        for t in range(steps):
            keys = [0, 1, 0, 0] if flags[t] else [0, 0, 0, 0]
            w.add_step(
                applied[t], obs[t + 1], 0.0, t == steps - 1, False, keys=keys, intervention=bool(flags[t]),
                agent_action=agent[t],
            )  # fmt: skip
        w.end_episode(success=True)
    return {"obs": obs, "agent": agent, "applied": applied}


FLAGS = [0, 0, 1, 1, 1, 0, 0, 1, 0, 0]


def test_round_trip_is_schema_2_and_plain_files_stay_1(tmp_path: Path) -> None:
    path = tmp_path / "assist.h5"
    arrays = write_assisted(path, FLAGS)
    with h5py.File(path) as f:
        assert f.attrs["schema_version"] == 2 and bool(f.attrs["assisted"])
        assert f["episode_0/interventions"].dtype == np.uint8
    demos = validate(path)
    assert demos.metadata.assisted and demos.metadata.schema_version == 2
    ep = demos.episodes[0]
    assert ep.interventions is not None and ep.agent_actions is not None
    assert ep.interventions.tolist() == FLAGS
    np.testing.assert_array_equal(ep.agent_actions, arrays["agent"])
    np.testing.assert_array_equal(ep.actions, arrays["applied"])
    plain = write_synthetic_demos(tmp_path / "plain.h5")
    with h5py.File(plain) as f:
        assert f.attrs["schema_version"] == 1 and "assisted" not in f.attrs
        assert "interventions" not in f["episode_0"]
    assert load_demos(plain).episodes[0].interventions is None


def test_an_older_reader_refuses_an_assisted_file_with_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """demo-rl before schema 2 checks the version first: a clear error, never a silent misread."""
    path = tmp_path / "assist.h5"
    write_assisted(path, FLAGS)
    plain = write_synthetic_demos(tmp_path / "plain.h5")
    monkeypatch.setattr(schema_module, "SCHEMA_VERSION", 1)
    with pytest.raises(DemoFileError, match=r"schema version 2 is newer than supported \(1\); upgrade demo-rl"):
        load_demos(path)
    assert load_demos(plain).num_episodes == 3  # files without assistance are still read


def test_counts_and_demos_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "assist.h5"
    write_assisted(path, FLAGS)
    counts = count_interventions(load_demos(path).episodes)
    assert (counts.intervention_steps, counts.takeovers, counts.steps, counts.episodes_with) == (4, 2, 10, 1)
    assert flag_runs(np.array([1, 1, 0, 1])) == 2 and flag_runs(np.zeros(3)) == 0
    assert main(["demos", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "interventions: 4 of 10 steps (40.0 %) driven by the person, 2 takeovers, in 1 of 1 episodes" in out
    assert "(schema 2," in out
    assert main(["demos", "info", "--json", str(path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["interventions"]["intervention_steps"] == 4
    plain = write_synthetic_demos(tmp_path / "plain.h5")
    assert main(["demos", "info", str(plain)]) == 0
    assert "interventions" not in capsys.readouterr().out


def test_per_step_checks(tmp_path: Path) -> None:
    obs = np.zeros(22, np.float32)
    with DemoWriter(tmp_path / "a.h5", assisted_meta()) as w:
        w.begin_episode(obs, map_spec="A", driver="assist:car")
        with pytest.raises(DemoFileError, match="needs the intervention flag and the agent action"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0, 0, 0, 0])
        with pytest.raises(DemoFileError, match="agent action has shape"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, intervention=False, agent_action=[0.0])
        with pytest.raises(DemoFileError, match="NaN or inf"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, intervention=False, agent_action=[np.nan, 0])
        with pytest.raises(DemoFileError, match="outside the action space"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, intervention=True, agent_action=[2.0, 0])
        assert w.episode_steps == 0  # a refused step is not recorded
        w.discard_episode()
    with DemoWriter(tmp_path / "p.h5", synthetic_metadata()) as w:
        w.begin_episode(obs, map_spec="A", driver="human")
        with pytest.raises(DemoFileError, match="the file is not assisted"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, intervention=True, agent_action=[0, 0])
        w.discard_episode()


def test_assisted_and_plain_do_not_mix(tmp_path: Path) -> None:
    plain = write_synthetic_demos(tmp_path / "plain.h5")
    with pytest.raises(DemoFileError, match="cannot append, one holds assisted driving"):
        DemoWriter(plain, assisted_meta())
    with pytest.raises(DemoFileError, match="needs schema version 2"):
        dataclasses.replace(synthetic_metadata(), assisted=True, schema_version=1)


def test_reader_checks_the_datasets(tmp_path: Path) -> None:
    path = tmp_path / "assist.h5"
    write_assisted(path, FLAGS)
    with h5py.File(path, "a") as f:
        del f["episode_0/agent_actions"]
    with pytest.raises(DemoFileError, match="episode_0: an assisted episode needs both"):
        load_demos(path)
    other = tmp_path / "other.h5"
    write_assisted(other, FLAGS)
    with h5py.File(other, "a") as f:
        f["episode_0/interventions"][3] = 2
    with pytest.raises(DemoFileError, match="interventions must be 0 or 1"):
        load_demos(other)
