"""DemoWriter: round trip, append, discard, per-step checks, interrupted writes."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import gymnasium
import h5py
import numpy as np
import pytest

from demo_rl.data import DemoWriter, load_demos
from demo_rl.data.commit import partial_path
from demo_rl.data.schema import DemoMetadata, ObsField, layout_from_dicts
from demo_rl.data.testing import synthetic_metadata, write_episode
from demo_rl.errors import DemoFileError


def _record(w: DemoWriter, rng: np.random.Generator, steps: int, **begin: object) -> dict[str, np.ndarray]:
    """Record one episode with keys and return the arrays that went in."""
    obs = rng.normal(size=(steps + 1, 22)).astype(np.float32)
    acts = rng.uniform(-1, 1, size=(steps, 2)).astype(np.float32)
    rews = rng.normal(size=steps)
    keys = rng.integers(0, 2, size=(steps, 4)).astype(np.uint8)
    kwargs = {"map_spec": "A", "driver": "human", "participant": "alice", "seed": 7, "difficulty": 0.3}
    kwargs.update(begin)
    w.begin_episode(obs[0], **kwargs)  # type: ignore[arg-type]
    for t in range(steps):
        w.add_step(acts[t], obs[t + 1], rews[t], t == steps - 1, False, keys=keys[t].astype(bool))
    return {"obs": obs, "acts": acts, "rews": rews, "keys": keys}


def test_round_trip(tmp_path: Path, meta: DemoMetadata) -> None:
    rng = np.random.default_rng(1)
    path = tmp_path / "rt.h5"
    with DemoWriter(path, meta) as w:
        a = _record(w, rng, 12)
        assert w.end_episode(success=True, time_s=0.6) == 0
        b = _record(w, rng, 5, map_spec={"name": "inline", "obstacles": []}, driver="heuristic", seed=None)
        assert w.end_episode(success=False) == 1
        assert (w.episodes_written, w.steps_written) == (2, 17)

    demos = load_demos(path)
    assert demos.num_episodes == 2 and demos.num_steps == 17 and demos.skipped_incomplete == 0
    got = demos.metadata
    assert got.env_id == meta.env_id and got.observation_space == meta.observation_space
    assert got.observation_layout == meta.observation_layout and got.key_names == meta.key_names
    assert got.env_config == meta.env_config and got.created_utc == meta.created_utc
    e0, e1 = demos.episodes
    np.testing.assert_array_equal(e0.observations, a["obs"])
    np.testing.assert_array_equal(e0.actions, a["acts"])
    np.testing.assert_array_equal(e0.rewards, a["rews"])
    np.testing.assert_array_equal(e0.key_states, a["keys"])
    assert e0.terminations.tolist() == [False] * 11 + [True] and not e0.truncations.any()
    assert (e0.success, e0.time_s, e0.map_spec, e0.seed, e0.difficulty) == (True, 0.6, "A", 7, 0.3)
    assert (e0.participant, e0.driver, e0.index) == ("alice", "human", 0)
    np.testing.assert_array_equal(e1.observations, b["obs"])
    assert e1.seed is None and e1.time_s == pytest.approx(5 / 20.0)
    assert json.loads(e1.map_spec)["name"] == "inline" and e1.map_name == "inline"
    with h5py.File(path) as f:
        assert (f.attrs["total_episodes"], f.attrs["total_steps"]) == (2, 17)
        assert f.attrs["schema_version"] == 1 and f["episode_0"].attrs["complete"]


def test_file_exists_with_metadata_before_any_episode(tmp_path: Path, meta: DemoMetadata) -> None:
    path = tmp_path / "sub" / "empty.h5"
    DemoWriter(path, meta).close()
    demos = load_demos(path)
    assert demos.num_episodes == 0 and demos.metadata.env_id == "demo_rl/CarMaze-v0"


def test_append_continues_ids(demo_file: Path, meta: DemoMetadata) -> None:
    with DemoWriter(demo_file, synthetic_metadata()) as w:
        assert w.episodes_written == 3 and w.steps_written == 30
        write_episode(w, np.random.default_rng(5), steps=4)
    demos = load_demos(demo_file)
    assert [ep.index for ep in demos.episodes] == [0, 1, 2, 3] and demos.num_steps == 34


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"obs_dim": 24}, "observation space differs"),
        ({"env_id": "demo_rl/DroneMaze-v0"}, "env id differs"),
        ({"key_names": ("w", "a", "s", "d")}, "key names differ"),
        ({"control_rate_hz": 10.0}, "control rate differs"),
    ],
)
def test_append_mismatch(demo_file: Path, change: dict, expected: str) -> None:
    with pytest.raises(DemoFileError, match=expected) as exc:
        DemoWriter(demo_file, synthetic_metadata(**change))
    assert str(exc.value).startswith(f"{demo_file}: cannot append") and "\n" not in str(exc.value)


def test_append_mismatch_layout_and_action_space(demo_file: Path, meta: DemoMetadata) -> None:
    layout = (*meta.observation_layout[:-1], ObsField("progress", 20, 22, 2.0))
    other = replace(meta, observation_layout=layout)
    with pytest.raises(DemoFileError, match=r"layout differs at field 3 \('progress'\): scale 1.0 vs 2.0"):
        DemoWriter(demo_file, other)
    wide = gymnasium.spaces.Box(-2.0, 2.0, (2,), np.float32)
    with pytest.raises(DemoFileError, match="action space differs"):
        DemoWriter(demo_file, replace(meta, action_space=wide))


def test_overwrite_replaces(demo_file: Path) -> None:
    DemoWriter(demo_file, synthetic_metadata(obs_dim=24), overwrite=True).close()
    demos = load_demos(demo_file)
    assert demos.num_episodes == 0 and demos.metadata.observation_space.shape == (24,)


def test_discard_episode(tmp_path: Path, meta: DemoMetadata) -> None:
    rng = np.random.default_rng(2)
    path = tmp_path / "d.h5"
    with DemoWriter(path, meta) as w:
        _record(w, rng, 6)
        assert w.in_episode and w.episode_steps == 6
        assert w.discard_episode() and not w.in_episode and not w.discard_episode()
        kept = _record(w, rng, 3)
        w.end_episode(success=True)
    demos = load_demos(path)
    assert demos.num_episodes == 1
    np.testing.assert_array_equal(demos.episodes[0].observations, kept["obs"])


def test_scripted_episode_without_keys_and_with_infos(tmp_path: Path) -> None:
    meta = synthetic_metadata(info_keys=("progress",))
    path = tmp_path / "s.h5"
    with DemoWriter(path, meta) as w:
        write_episode(w, np.random.default_rng(0), steps=5, driver="heuristic", with_keys=False)
    ep = load_demos(path).episodes[0]
    assert ep.key_states is None and ep.driver == "heuristic"
    assert ep.infos["progress"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]  # row 0 from reset
    with h5py.File(path) as f:
        assert "key_states" not in f["episode_0"] and not f["episode_0"].attrs["has_key_states"]


@pytest.mark.parametrize(
    ("action", "obs", "reward", "keys", "expected"),
    [
        ([np.nan, 0.0], None, 0.0, None, r"step 0: action \[nan, 0.0\] contains NaN"),
        ([1.5, 0.0], None, 0.0, None, r"step 0: action \[1.5, 0.0\] is outside the action space \[-1, 1\]"),
        ([0.0], None, 0.0, None, r"step 0: action has shape \(1,\), expected \(2,\)"),
        ([0.0, 0.0], np.zeros(21), 0.0, None, r"step 0: observation has shape \(21,\), expected \(22,\)"),
        ([0.0, 0.0], None, float("inf"), None, "step 0: reward inf is not finite"),
        ([0.0, 0.0], None, 0.0, [1, 0, 0], r"step 0: key states have shape \(3,\), expected \(4,\)"),
    ],
)
def test_add_step_rejects_bad_data(
    tmp_path: Path,
    meta: DemoMetadata,
    action: list,
    obs: np.ndarray | None,
    reward: float,
    keys: list | None,
    expected: str,
) -> None:
    with DemoWriter(tmp_path / "bad.h5", meta) as w:
        w.begin_episode(np.zeros(22), map_spec="A", driver="human")
        with pytest.raises(DemoFileError, match=expected):
            w.add_step(action, np.zeros(22) if obs is None else obs, reward, False, False, keys=keys)
        w.discard_episode()


def test_protocol_errors(tmp_path: Path, meta: DemoMetadata) -> None:
    w = DemoWriter(tmp_path / "p.h5", meta)
    with pytest.raises(RuntimeError, match="no episode in progress"):
        w.add_step([0, 0], np.zeros(22), 0.0, False, False)
    w.begin_episode(np.zeros(22), map_spec="A", driver="human")
    with pytest.raises(RuntimeError, match="an episode is in progress"):
        w.begin_episode(np.zeros(22), map_spec="A", driver="human")
    with pytest.raises(DemoFileError, match="no steps; discard it instead"):
        w.end_episode(success=False)
    w.add_step([0, 0], np.zeros(22), 0.0, False, False, keys=[0, 0, 0, 0])
    with pytest.raises(DemoFileError, match="on every step of an episode or on none"):
        w.add_step([0, 0], np.zeros(22), 0.0, True, False)
    w.add_step([0, 0], np.zeros(22), 0.0, True, False, keys=[1, 0, 0, 0])
    with pytest.raises(RuntimeError, match="already terminated"):
        w.add_step([0, 0], np.zeros(22), 0.0, False, False, keys=[0, 0, 0, 0])
    with pytest.warns(UserWarning, match="unfinished episode of 2 steps"):
        w.close()
    with pytest.raises(RuntimeError, match="closed"):
        w.begin_episode(np.zeros(22), map_spec="A", driver="human")
    assert load_demos(tmp_path / "p.h5").num_episodes == 0


def test_exception_in_with_block_drops_episode_silently(tmp_path: Path, meta: DemoMetadata) -> None:
    path = tmp_path / "x.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(KeyError), DemoWriter(path, meta) as w:
            _record(w, np.random.default_rng(0), 3)
            raise KeyError("browser went away")
    assert load_demos(path).num_episodes == 0


@pytest.mark.parametrize("atomic", [True, False])
def test_interrupted_in_place_write_is_ignored_then_replaced(tmp_path: Path, meta: DemoMetadata, atomic: bool) -> None:
    path = tmp_path / "i.h5"
    with DemoWriter(path, meta, atomic=False) as w:
        write_episode(w, np.random.default_rng(0), steps=4)
    with h5py.File(path, "a") as f:  # what a kill during an in-place write of episode_1 leaves behind
        g = f.create_group("episode_1")
        g.create_dataset("observations", data=np.zeros((3, 22), np.float32))
    demos = load_demos(path)
    assert demos.num_episodes == 1 and demos.skipped_incomplete == 1
    with DemoWriter(path, meta, atomic=atomic) as w:
        assert w.episodes_written == 1
        write_episode(w, np.random.default_rng(1), steps=6)
    demos = load_demos(path)
    assert [ep.num_steps for ep in demos.episodes] == [4, 6] and demos.skipped_incomplete == 0


def test_stale_partial_copy_is_removed(tmp_path: Path, meta: DemoMetadata) -> None:
    path = tmp_path / "s.h5"
    DemoWriter(path, meta).close()
    stale = partial_path(path, pid=999_999)
    stale.write_bytes(b"left by a killed writer")
    with DemoWriter(path, meta) as w:
        write_episode(w, np.random.default_rng(0), steps=2)
    assert not stale.exists() and not list(tmp_path.glob(".*.partial"))
    assert load_demos(path).num_episodes == 1


def test_metadata_validation(meta: DemoMetadata) -> None:
    with pytest.raises(DemoFileError, match="only gymnasium Box spaces"):
        replace(meta, action_space=gymnasium.spaces.Discrete(4))  # type: ignore[arg-type]
    with pytest.raises(DemoFileError, match=r"does not fit the observation shape \(22,\)"):
        replace(meta, observation_layout=(ObsField("x", 20, 30),))
    with pytest.raises(DemoFileError, match="unknown key 'units'"):
        replace(meta, observation_layout=layout_from_dicts([{"name": "x", "start": 0, "stop": 2, "units": "m"}]))
    with pytest.raises(DemoFileError, match="env_config is not JSON-serialisable"):
        replace(meta, env_config={"f": object()})
    with pytest.raises(DemoFileError, match="key_names must be distinct"):
        replace(meta, key_names=("up", "up"))


def test_failed_write_keeps_the_episode_for_a_retry(tmp_path: Path, meta: DemoMetadata) -> None:
    path = tmp_path / "moved.h5"
    with DemoWriter(path, meta) as w:
        _record(w, np.random.default_rng(0), 3)
        path.rename(tmp_path / "elsewhere.h5")
        with pytest.raises(DemoFileError, match="cannot write the episode, it is kept in memory"):
            w.end_episode(success=True)
        assert w.in_episode and w.episode_steps == 3
        (tmp_path / "elsewhere.h5").rename(path)
        assert w.end_episode(success=True) == 0
    assert load_demos(path).num_episodes == 1
