"""Export to Minari 0.5: the dataset loads with minari.load_dataset and minari.MinariDataset."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from demo_rl.data import default_dataset_id, export_minari, load_demos, load_many
from demo_rl.data.testing import write_synthetic_demos
from demo_rl.errors import ConfigError, DemoFileError

minari = pytest.importorskip("minari")


def _assert_same(dataset: object, demos_path: Path) -> None:
    demos = load_demos(demos_path)
    assert dataset.total_episodes == demos.num_episodes  # type: ignore[attr-defined]
    assert dataset.total_steps == demos.num_steps  # type: ignore[attr-defined]
    assert dataset.observation_space == demos.metadata.observation_space  # type: ignore[attr-defined]
    assert dataset.action_space == demos.metadata.action_space  # type: ignore[attr-defined]
    for got, ep in zip(dataset.iterate_episodes(), demos.episodes, strict=True):  # type: ignore[attr-defined]
        np.testing.assert_array_equal(got.observations, ep.observations)
        np.testing.assert_array_equal(got.actions, ep.actions)
        np.testing.assert_array_equal(got.rewards, ep.rewards)
        np.testing.assert_array_equal(got.terminations, ep.terminations)
        np.testing.assert_array_equal(got.truncations, ep.truncations)


def test_export_loads_with_minari(demo_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "datasets"
    data_dir = export_minari(demo_file, out)
    assert data_dir == out / "demo_rl/CarMaze/demos-v0/data"
    assert sorted(p.name for p in data_dir.iterdir()) == ["main_data.hdf5", "metadata.json"]

    _assert_same(minari.MinariDataset(data_dir), demo_file)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    dataset = minari.load_dataset("demo_rl/CarMaze/demos-v0")
    _assert_same(dataset, demo_file)
    assert dataset.spec.env_spec.id == "demo_rl/CarMaze-v0"
    assert dataset.spec.env_spec.kwargs == {"map": "A", "lidar_rays": 16}
    assert "demo_rl/CarMaze/demos-v0" in minari.list_local_datasets()
    meta = next(iter(dataset.storage.get_episode_metadata([1])))
    assert meta["participant"] == "p1" and meta["map"] == "A" and isinstance(meta["seed"], int)
    info = json.loads((data_dir / "metadata.json").read_text())
    assert info["demo_rl"]["key_names"] == ["up", "down", "left", "right"]


def test_demo_file_is_a_minari_main_data_file(demo_file: Path, tmp_path: Path) -> None:
    """The demo file itself, placed next to the exported metadata.json, is readable by Minari."""
    data_dir = export_minari(demo_file, tmp_path / "out", dataset_id="raw-v0")
    shutil.copyfile(demo_file, data_dir / "main_data.hdf5")
    _assert_same(minari.MinariDataset(data_dir), demo_file)


def test_export_of_several_files_renumbers(tmp_path: Path) -> None:
    a = write_synthetic_demos(tmp_path / "a.h5", episodes=2, steps=3, seed=1)
    b = write_synthetic_demos(tmp_path / "b.h5", episodes=2, steps=5, seed=2)
    data_dir = export_minari(load_many([a, b]), tmp_path / "out", dataset_id="demo_rl/both-v1")
    dataset = minari.MinariDataset(data_dir)
    assert dataset.total_episodes == 4 and dataset.total_steps == 16
    assert [len(ep) for ep in dataset] == [3, 3, 5, 5]


def test_export_errors(demo_file: Path, tmp_path: Path) -> None:
    export_minari(demo_file, tmp_path, dataset_id="x-v0")
    with pytest.raises(DemoFileError, match="already exists"):
        export_minari(demo_file, tmp_path, dataset_id="x-v0")
    with pytest.raises(ConfigError, match="invalid Minari dataset id 'no version'"):
        export_minari(demo_file, tmp_path, dataset_id="no version")
    assert not list(tmp_path.glob(".*partial*"))


def test_default_dataset_id(demo_file: Path) -> None:
    meta = load_demos(demo_file).metadata
    assert default_dataset_id(meta, "sessions/alice 2.h5") == "demo_rl/CarMaze/alice_2-v0"


def _record_like_the_recorder(path: Path, maps: list[str]) -> Path:
    """Real car episodes, one per entry of ``maps`` (a built-in name or a map's JSON), with the recorder's
    metadata: the map is stored per episode, ``env_config`` is empty."""
    import gymnasium

    from demo_rl.data import DemoMetadata, DemoWriter
    from demo_rl.envs.registration import ENV_IDS

    env = gymnasium.make(ENV_IDS["car"], map=maps[0])
    with DemoWriter(path, DemoMetadata.for_env(env, env_config={})) as w:
        for seed, spec in enumerate(maps):
            env.unwrapped.set_task(map=spec)  # type: ignore[attr-defined]
            obs, _ = env.reset(seed=seed)
            w.begin_episode(obs, map_spec=spec, driver="human", seed=seed)
            for _ in range(5):
                obs, reward, terminated, truncated, _ = env.step(np.array([1.0, 0.2], dtype=np.float32))
                w.add_step([1.0, 0.2], obs, reward, terminated, truncated)
            w.end_episode(success=False, truncate=True)
    env.close()
    return path


def _recovered_map(out: Path, monkeypatch: pytest.MonkeyPatch, dataset_id: str) -> object:
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    env = minari.load_dataset(dataset_id).recover_environment()
    env.reset(seed=123)
    maze_map = env.unwrapped.maze_map
    env.close()
    return maze_map


@pytest.mark.parametrize("which", ["builtin", "file"])
def test_recover_environment_rebuilds_the_recorded_map(
    which: str, tmp_path: Path, map_file: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from demo_rl.maps.builtin import resolve_map

    spec = "B" if which == "builtin" else resolve_map(map_file).to_json()  # the recorder stores a file's JSON
    demos = _record_like_the_recorder(tmp_path / "rec.h5", [spec, spec])
    data_dir = export_minari(demos, tmp_path / "out", dataset_id="rec-v0")
    got = _recovered_map(tmp_path / "out", monkeypatch, "rec-v0")
    want = resolve_map(spec)
    assert got.fingerprint() == want.fingerprint() and got.name == want.name  # type: ignore[attr-defined]
    info = json.loads((data_dir / "metadata.json").read_text())["demo_rl"]["maps"]
    assert info["shared"] and info["count"] == 1 and info["labels"] == [want.name]


def test_different_maps_are_said_and_kept_per_episode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from demo_rl.cli.app import main

    demos = _record_like_the_recorder(tmp_path / "mixed.h5", ["A", "B", "A"])
    out = tmp_path / "out"
    assert main(["demos", "export", str(demos), "--out", str(out), "--dataset-id", "mixed-v0"]) == 0
    printed = capsys.readouterr().out
    assert "note: The episodes were recorded on 2 different maps (A, B)" in printed
    metadata = json.loads((out / "mixed-v0" / "data" / "metadata.json").read_text())
    assert metadata["demo_rl"]["maps"] == {
        "shared": False,
        "count": 2,
        "labels": ["A", "B"],
        "note": metadata["demo_rl"]["maps"]["note"],
    }
    assert "2 different maps" in metadata["description"] and "episode metadata 'map'" in metadata["description"]
    dataset = minari.MinariDataset(out / "mixed-v0" / "data")
    assert "map" not in dataset.spec.env_spec.kwargs
    assert [m["map"] for m in dataset.storage.get_episode_metadata([0, 1, 2])] == ["A", "B", "A"]
    assert _recovered_map(out, monkeypatch, "mixed-v0").name not in ("A", "B")  # a random map
