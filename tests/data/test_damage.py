"""Damage is never OK: flipped bytes in a shipped demo file, a damaged stored map, counters that disagree.

The flipped-byte files are built from ``demos/car_human_model.h5`` (20 episodes, 4,245 steps), as issue 34 found
them: four flipped bytes in the last 4 kB that break the checksum of the last episode's attributes (``demos
validate`` said OK with 19 episodes), and one flipped byte inside an episode's stored map JSON, which sits in the
global heap, without a checksum (``validate`` never parsed it).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import pytest

from demo_rl.cli.app import main
from demo_rl.damage import skipping_damaged
from demo_rl.data import load_demos, validate
from demo_rl.errors import DemoFileError

SHIPPED = Path(__file__).resolve().parents[2] / "demos" / "car_human_model.h5"


def flipped_header(out: Path) -> Path:
    """The shipped file with four bytes flipped in its last 4 kB, inside the fractal heap block that holds the
    last episode's (dense) attributes, whose checksum they break."""
    data = bytearray(SHIPPED.read_bytes())
    at = data.rfind(b"FHDB")  # the last fractal-heap direct block: episode_19's attributes
    assert at >= len(data) - 4096, "the block is in the file's last 4 kB"
    for k in range(4):
        data[at + 64 + 37 * k] ^= 0x10
    out.write_bytes(bytes(data))
    return out


def flipped_map(out: Path) -> tuple[Path, str]:
    """The shipped file with one byte flipped inside an episode's stored map JSON; returns the episode's name."""
    data = bytearray(SHIPPED.read_bytes())
    with h5py.File(SHIPPED) as f:
        text = f["episode_7"].attrs["map"]
    blob = (text if isinstance(text, bytes) else text.encode()).strip()
    at = data.find(blob)
    assert at > 0 and data.find(blob, at + 1) == -1, "the map is stored once"
    colon = at + blob.index(b":", len(blob) // 2)
    data[colon] ^= 0x01  # a ':' in the middle becomes ';': no longer JSON
    out.write_bytes(bytes(data))
    return out, "episode_7"


def test_the_shipped_file_is_valid_and_its_counters_agree() -> None:
    demos = validate(SHIPPED)
    assert demos.num_episodes == 20 and demos.num_steps == 4245 and demos.skipped_incomplete == 0


def test_flipped_header_bytes_are_a_damaged_episode_not_an_interrupted_write(tmp_path: Path) -> None:
    path = flipped_header(tmp_path / "flipped.h5")
    for read in (validate, load_demos):
        with pytest.raises(DemoFileError) as info:
            read(path)
        message = str(info.value)
        assert message.startswith(f"{path}: 1 damaged episode(s) (episode_19)") and "\n" not in message, message
        assert "counts 20 episodes and 4,245 steps, 19 episodes and 4,094 steps are readable" in message
        assert "--skip-damaged" in message
    demos = load_demos(path, skip_damaged=True)
    assert demos.num_episodes == 19 and demos.skipped_damaged == (f"{path}: episode_19",)


def test_a_flipped_byte_in_a_stored_map_is_a_damaged_episode(tmp_path: Path) -> None:
    path, name = flipped_map(tmp_path / "map.h5")
    with pytest.raises(DemoFileError, match=rf"\({name}\): {name}: its stored map is not valid JSON"):
        validate(path)
    with skipping_damaged():
        demos = load_demos(path)
    assert demos.num_episodes == 19 and [p.rsplit(": ", 1)[1] for p in demos.skipped_damaged] == [name]


def test_counters_that_disagree_with_the_episodes_are_damage(tmp_path: Path) -> None:
    steps = tmp_path / "steps.h5"
    steps.write_bytes(SHIPPED.read_bytes())
    with h5py.File(steps, "a") as f:
        f.attrs["total_steps"] = 4000
    with pytest.raises(DemoFileError, match="counts 4,000 steps in its 20 finished episodes, they hold 4,245"):
        validate(steps)
    gone = tmp_path / "gone.h5"
    gone.write_bytes(SHIPPED.read_bytes())
    with h5py.File(gone, "a") as f:
        del f["episode_19"]
    with pytest.raises(
        DemoFileError, match=r"\(episode_19\): episode_19: is missing \(the file counts it as finished\)"
    ):
        validate(gone)
    unmarked = tmp_path / "unmarked.h5"
    unmarked.write_bytes(SHIPPED.read_bytes())
    with h5py.File(unmarked, "a") as f:
        del f["episode_4"].attrs["complete"]
    with pytest.raises(DemoFileError, match="episode_4: the file counts it as finished but it is not marked complete"):
        validate(unmarked)
    with h5py.File(unmarked, "a") as f:
        f.attrs["total_episodes"] = -3
    with pytest.raises(DemoFileError, match="'total_episodes' is not a count"):
        validate(unmarked)


def test_validate_and_training_refuse_a_damaged_file_and_skip_damaged_says_how_many(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = flipped_header(tmp_path / "flipped.h5")
    assert main(["demos", "validate", str(path)]) == 1
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and "episode_19" in captured.err
    config = tmp_path / "tiny.yaml"
    config.write_text("bc: {epochs: 1, batch_size: 64}\neval_maps: []\nppo: {net_arch: [8]}\n")
    base = ["pretrain", "--method", "bc", "--vehicle", "car", "--demos", str(path), "--config", str(config)]
    assert main([*base, "--out", str(tmp_path / "refused"), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: 1 damaged episode(s)") and "--skip-damaged" in err[0]
    assert not (tmp_path / "refused" / "policy.zip").exists()
    assert main([*base, "--out", str(tmp_path / "run"), "--no-progress", "--skip-damaged"]) == 0
    err = capsys.readouterr().err
    assert f"warning: {path}: skipped 1 damaged episode(s) (episode_19;" in err
    assert (tmp_path / "run" / "policy.zip").exists()
    assert main([*base, "--out", str(tmp_path / "again"), "--no-progress"]) == 1  # the flag lasted one command
    capsys.readouterr()


def test_the_writer_refuses_to_append_to_a_damaged_file_and_keeps_it(tmp_path: Path) -> None:
    """The writer took an unreadable counted group for an interrupted write (its repair removes those); now
    opening the file for appending is refused, and the file is left as it was."""
    from demo_rl.data import DemoWriter, read_metadata

    path = flipped_header(tmp_path / "flipped.h5")
    before = path.read_bytes()
    with pytest.raises(DemoFileError, match="episode_19 is damaged: its attributes cannot be read"):
        DemoWriter(path, read_metadata(path))
    assert path.read_bytes() == before
