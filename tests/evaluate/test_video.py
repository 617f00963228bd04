"""Episode videos: real MP4 files (imageio-ffmpeg), at a watchable size, written frame by frame."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import imageio_ffmpeg
import numpy as np
import pytest

from demo_rl.errors import ConfigError
from demo_rl.evaluate import EvaluationConfig, evaluate, evaluation
from demo_rl.evaluate.video import VIDEO_LONG_SIDE, VideoWriter
from demo_rl.maps.io import save_map
from demo_rl.maps.model import MazeMap


@pytest.fixture
def wall_file(tmp_path: Path, wall_map: MazeMap) -> Path:
    return save_map(wall_map, tmp_path / "wall.json")


def _read(path: Path) -> tuple[dict[str, Any], list[np.ndarray]]:
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    return meta, frames


def test_the_writer_makes_a_readable_mp4_of_every_frame(tmp_path: Path) -> None:
    colours = [(200, 30, 30), (30, 200, 30), (30, 30, 200)] * 3
    with VideoWriter(tmp_path / "sub" / "clip", fps=10) as video:
        for c in colours:
            video.append(np.tile(np.array(c, np.uint8), (301, 475, 1)))  # odd sizes: padded to 16 px blocks
    assert video.path == tmp_path / "sub" / "clip.mp4" and video.frames == 9 and video.size == (480, 304)
    assert imageio_ffmpeg.count_frames_and_secs(str(video.path)) == (9, pytest.approx(0.9, abs=0.05))
    meta, frames = _read(video.path)
    assert meta["size"] == (480, 304) and meta["fps"] == pytest.approx(10.0)
    assert len(frames) == 9
    for frame, c in zip(frames, colours, strict=True):
        assert np.abs(frame[150, 200].astype(int) - c).max() < 25  # the colour survived the encoding
    with pytest.raises(ConfigError, match="a frame of"), VideoWriter(tmp_path / "bad", fps=10) as bad:
        bad.append(np.zeros((32, 32, 3), np.uint8))
        bad.append(np.zeros((48, 32, 3), np.uint8))
    with pytest.raises(ConfigError, match="no frames"):
        VideoWriter(tmp_path / "empty", fps=10).close()


class Counting:
    """The heuristic driver, counting its steps."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.steps = 0

    def reset(self, env: gym.Env[Any, Any]) -> None:
        self.inner.reset(env)

    def act(self, obs: np.ndarray, env: gym.Env[Any, Any]) -> np.ndarray:
        self.steps += 1
        return np.asarray(self.inner.act(obs, env))


def test_evaluate_streams_960_px_frames_into_the_file(
    wall_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    agents: list[Counting] = []
    real_load = evaluation.load_agent

    def load(spec: str, vehicle: str, env: Any) -> Counting:
        agents.append(Counting(real_load(spec, vehicle, env)))
        return agents[-1]

    seen: list[tuple[int, int]] = []  # (agent steps so far, frame width) at every frame the writer got
    real_append = VideoWriter.append

    def append(self: VideoWriter, frame: np.ndarray) -> None:
        seen.append((agents[0].steps, frame.shape[1]))
        real_append(self, frame)

    monkeypatch.setattr(evaluation, "load_agent", load)
    monkeypatch.setattr(VideoWriter, "append", append)
    result = evaluate(EvaluationConfig(vehicle="car", maps=(str(wall_file),), video_dir=tmp_path / "videos"))
    (video,) = result.videos
    (record,) = result.records
    assert video == tmp_path / "videos" / "wall_heuristic_ep0.mp4"
    # Frames went to the writer while the episode ran (one every 2 steps, the first before any), not at its end.
    steps = [s for s, _ in seen]
    assert steps[0] == 0 and steps[-1] == record.steps and steps == sorted(steps)
    assert len(steps) == 1 + record.steps // 2 + record.steps % 2
    assert {w for _, w in seen} == {VIDEO_LONG_SIDE}  # the 40 × 30 m map: 960 × 720 px
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert n == len(seen) and secs == pytest.approx(len(seen) / 10.0, abs=0.15)
    meta, _ = _read(video)
    assert meta["size"] == (960, 720)
