"""Episode videos: H.264 MP4 through ``imageio-ffmpeg`` (whose wheel ships an ffmpeg binary), streamed.

:class:`VideoWriter` hands every frame to ffmpeg as it is rendered, so an episode's video never sits in memory
(a 150 s episode is 1500 frames of ~1.5 MB at 960 px; kept as a list, two of them took 2.5 GB). Frames are
drawn with :data:`VIDEO_LONG_SIDE` pixels along the arena's longer side (:func:`render_video_frame`) and
padded to a multiple of 16 pixels, which H.264 players handle best.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Generator
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from demo_rl.errors import ConfigError

VIDEO_LONG_SIDE = 960
"""Pixels along the arena's longer side of a video frame."""
MACRO_BLOCK = 16
"""Frames are padded (bottom and right, with the edge pixels) to a multiple of this."""
QUALITY = 7
"""imageio-ffmpeg's quality, 0–10 (higher: larger files, sharper lines)."""


def require_ffmpeg() -> None:
    """Fail early (before any episode runs) if videos cannot be written.

    Raises:
        ConfigError: If the ``imageio-ffmpeg`` package is not installed.
    """
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ConfigError("writing videos needs the imageio-ffmpeg package: pip install imageio-ffmpeg")


def render_video_frame(env: Any) -> np.ndarray:
    """The current state of a maze env as a video frame (RGB uint8, :data:`VIDEO_LONG_SIDE` px long side).

    Args:
        env: A maze env (wrapped or not).
    """
    from demo_rl.envs.rendering import render_frame

    return render_frame(env.unwrapped, long_side=VIDEO_LONG_SIDE)


class VideoWriter:
    """Stream RGB frames into ``stem.mp4``; the size is fixed by the first frame.

    Typical use::

        with VideoWriter(out_dir / "A_heuristic_ep0", fps=10) as video:
            for frame in frames:
                video.append(frame)
        print(video.path, video.frames)
    """

    def __init__(self, stem: str | Path, fps: float) -> None:
        """Prepare ``stem.mp4`` (nothing is written before the first frame).

        Args:
            stem: The file path without its suffix; its folder is created.
            fps: Frames per second of the video.

        Raises:
            ConfigError: If imageio-ffmpeg is missing or the folder cannot be created.
        """
        require_ffmpeg()
        self.path = Path(stem).with_suffix(".mp4")
        self.fps = float(fps)
        self.frames = 0
        """Frames written so far."""
        self.size: tuple[int, int] | None = None
        """``(width, height)`` of the video (after padding), once the first frame came."""
        self._gen: Generator[None, bytes | None, None] | None = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"{self.path.parent}: cannot create the video folder ({exc.strerror or exc})") from None

    def append(self, frame: np.ndarray) -> None:
        """Encode one frame (``(H, W, 3)`` uint8, the first frame's size) and forget it.

        Raises:
            ConfigError: If the frame's size differs from the first one's or ffmpeg fails.
        """
        rgb = np.ascontiguousarray(np.asarray(frame, dtype=np.uint8)[..., :3])
        h, w = rgb.shape[:2]
        pad_h, pad_w = -h % MACRO_BLOCK, -w % MACRO_BLOCK
        if pad_h or pad_w:
            rgb = np.pad(rgb, ((0, pad_h), (0, pad_w), (0, 0)), mode="edge")
        size = (rgb.shape[1], rgb.shape[0])
        if self._gen is None:
            self._start(size)
        elif size != self.size:
            raise ConfigError(f"{self.path}: a frame of {w}×{h} px in a video of {self.size} px (width, height)")
        assert self._gen is not None
        try:
            self._gen.send(rgb.tobytes())
        except (OSError, RuntimeError) as exc:
            raise ConfigError(f"{self.path}: cannot write the video ({exc})") from None
        self.frames += 1

    def _start(self, size: tuple[int, int]) -> None:
        import imageio_ffmpeg

        self.size = size
        self._gen = imageio_ffmpeg.write_frames(
            str(self.path),
            size,
            fps=self.fps,
            codec="libx264",
            quality=QUALITY,
            macro_block_size=MACRO_BLOCK,
            ffmpeg_log_level="error",
        )
        try:
            self._gen.send(None)  # starts ffmpeg
        except (OSError, RuntimeError) as exc:
            raise ConfigError(f"{self.path}: cannot start ffmpeg ({exc})") from None

    def close(self) -> Path:
        """Finish the file (idempotent) and return its path.

        Raises:
            ConfigError: If no frame was written.
        """
        if self._gen is not None:
            self._gen.close()
            self._gen = None
        if self.frames == 0:
            raise ConfigError(f"{self.path}: no frames to write")
        return self.path

    def __enter__(self) -> VideoWriter:
        """The writer itself."""
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Finish the file; after an error, close ffmpeg without raising for an empty video."""
        if exc_type is None:
            self.close()
        elif self._gen is not None:
            self._gen.close()
            self._gen = None


__all__ = ["VIDEO_LONG_SIDE", "VideoWriter", "render_video_frame", "require_ffmpeg"]
