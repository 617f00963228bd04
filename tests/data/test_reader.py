"""Reading and validating demo files: corrupt, wrong-schema, wrong-space and inconsistent files; concatenation."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from demo_rl.data import concat_demos, load_demos, load_many, read_metadata, validate
from demo_rl.data.schema import SCHEMA_VERSION
from demo_rl.data.testing import synthetic_metadata, write_synthetic_demos
from demo_rl.errors import DemoFileError


def _fails(path: Path, pattern: str) -> str:
    """Assert that both validate() and load_demos() raise the same one-line DemoFileError matching pattern."""
    with pytest.raises(DemoFileError, match=pattern) as exc:
        validate(path)
    with pytest.raises(DemoFileError) as exc2:
        load_demos(path)
    msg = str(exc.value)
    assert msg == str(exc2.value) and "\n" not in msg and msg.startswith(str(path))
    return msg


def test_validate_ok(demo_file: Path) -> None:
    demos = validate(demo_file)
    assert (demos.num_episodes, demos.num_steps) == (3, 30)
    assert read_metadata(demo_file).env_id == "demo_rl/CarMaze-v0"


def test_missing_file(tmp_path: Path) -> None:
    _fails(tmp_path / "nope.h5", "no such file")


def test_random_bytes(tmp_path: Path) -> None:
    path = tmp_path / "noise.h5"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    _fails(path, "not an HDF5 file")


def test_truncated_file(demo_file: Path) -> None:
    size = demo_file.stat().st_size
    with open(demo_file, "r+b") as fh:
        fh.truncate(size // 2)
    _fails(demo_file, "corrupt or truncated")


def test_truncated_to_header(demo_file: Path) -> None:
    with open(demo_file, "r+b") as fh:
        fh.truncate(100)
    _fails(demo_file, "corrupt or truncated|not an HDF5 file")


def _edit(path: Path, fn: Callable[[h5py.File], None]) -> Path:
    with h5py.File(path, "a") as f:
        fn(f)
    return path


def test_plain_hdf5_is_not_a_demo_file(tmp_path: Path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("x", data=[1, 2, 3])
    _fails(path, "not a demo-rl demo file")


@pytest.mark.parametrize("attr", ["schema_version", "env_id", "observation_space", "observation_layout", "total_steps"])
def test_missing_root_attribute(demo_file: Path, attr: str) -> None:
    _edit(demo_file, lambda f: f.attrs.__delitem__(attr))
    _fails(demo_file, f"missing metadata attribute '{attr}'")


def test_newer_schema_version(demo_file: Path) -> None:
    _edit(demo_file, lambda f: f.attrs.__setitem__("schema_version", SCHEMA_VERSION + 1))
    _fails(demo_file, f"schema version {SCHEMA_VERSION + 1} is newer than supported \\({SCHEMA_VERSION}\\)")


def test_garbled_json_attribute(demo_file: Path) -> None:
    _edit(demo_file, lambda f: f.attrs.__setitem__("action_space", "{not json"))
    _fails(demo_file, "metadata attribute 'action_space' is not valid JSON")


def _replace_dataset(name: str, data: np.ndarray, episode: int = 1) -> Callable[[h5py.File], None]:
    def fn(f: h5py.File) -> None:
        g = f[f"episode_{episode}"]
        del g[name]
        g.create_dataset(name, data=data)

    return fn


def test_obs_rows_not_matching_declared_space(demo_file: Path) -> None:
    _edit(demo_file, _replace_dataset("observations", np.zeros((11, 21), np.float32)))
    _fails(demo_file, r"episode_1: observations have shape \(11, 21\), expected \(T\+1, 22\)")


def test_inconsistent_lengths(demo_file: Path) -> None:
    _edit(demo_file, _replace_dataset("observations", np.zeros((10, 22), np.float32)))
    _fails(demo_file, r"episode_1: 10 observations for 10 actions \(expected actions \+ 1\)")


def test_rewards_length(demo_file: Path) -> None:
    _edit(demo_file, _replace_dataset("rewards", np.zeros(9)))
    _fails(demo_file, r"episode_1: rewards have shape \(9,\), expected \(10,\)")


def test_nan_actions(demo_file: Path) -> None:
    acts = np.zeros((10, 2), np.float32)
    acts[4, 1] = np.nan
    _edit(demo_file, _replace_dataset("actions", acts, episode=2))
    _fails(demo_file, "episode_2: actions contain NaN or inf at row 4")


def test_actions_outside_space(demo_file: Path) -> None:
    acts = np.zeros((10, 2), np.float32)
    acts[3] = [0.5, -1.5]
    _edit(demo_file, _replace_dataset("actions", acts))
    _fails(demo_file, r"episode_1: action \[0.5, -1.5\] at step 3 is outside the action space \[-1, 1\]")


def test_missing_dataset_and_attribute(demo_file: Path) -> None:
    _edit(demo_file, lambda f: f["episode_0"].__delitem__("truncations"))
    _fails(demo_file, "episode_0: missing dataset 'truncations'")
    path = write_synthetic_demos(demo_file.with_name("b.h5"))
    _edit(path, lambda f: f["episode_2"].attrs.__delitem__("success"))
    _fails(path, "episode_2: missing attribute 'success'")


def test_non_contiguous_ids(demo_file: Path) -> None:
    _edit(demo_file, lambda f: f.move("episode_1", "episode_7"))
    _fails(demo_file, r"episode ids are not contiguous \(episode_1 is missing\)")


def test_damaged_bytes_inside_a_dataset(demo_file: Path) -> None:
    """Datasets carry a Fletcher-32 checksum, so flipped data bytes are detected."""
    with h5py.File(demo_file) as f:
        offset = f["episode_1/actions"].id.get_chunk_info(0).byte_offset
    with open(demo_file, "r+b") as fh:
        fh.seek(offset)
        fh.write(b"\x7f\x7f\x7f\x7f")
    _fails(demo_file, "episode_1: unreadable, the file is corrupt or truncated")


def test_load_many_concatenates_compatible_files(tmp_path: Path) -> None:
    a = write_synthetic_demos(tmp_path / "a.h5", episodes=2, steps=5, seed=1)
    b = write_synthetic_demos(tmp_path / "b.h5", episodes=3, steps=7, seed=2)
    both = load_many([a, b])
    assert both.paths == (a, b) and both.num_episodes == 5 and both.num_steps == 31
    assert [ep.source for ep in both.episodes] == [str(a)] * 2 + [str(b)] * 3
    successful = both.filter(lambda ep: ep.success)
    assert successful.num_episodes == sum(ep.success for ep in both.episodes)


def test_load_many_rejects_incompatible_files(tmp_path: Path) -> None:
    a = write_synthetic_demos(tmp_path / "a.h5", episodes=1)
    b = write_synthetic_demos(tmp_path / "b.h5", episodes=1, metadata=synthetic_metadata(obs_dim=24))
    with pytest.raises(DemoFileError, match=rf"^{b} is incompatible with {a}: observation space differs"):
        load_many([a, b])
    with pytest.raises(DemoFileError, match="no demo files given"):
        concat_demos([])


def test_reading_does_not_modify_the_file(demo_file: Path) -> None:
    before = (demo_file.stat().st_mtime_ns, demo_file.stat().st_size)
    load_demos(demo_file)
    assert (demo_file.stat().st_mtime_ns, demo_file.stat().st_size) == before
    assert os.access(demo_file, os.R_OK)
