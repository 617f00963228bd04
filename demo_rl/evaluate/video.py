"""Episode videos: MP4 when an ffmpeg backend is installed, else an animated GIF (Pillow, always available)."""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from demo_rl.errors import ConfigError

MAX_SIDE = 480
"""Frames are downscaled so that their longer side is at most this many pixels."""


def mp4_available() -> bool:
    """True if imageio can write MP4 here (the ``imageio-ffmpeg`` or ``av`` package is installed)."""
    return any(importlib.util.find_spec(name) is not None for name in ("imageio_ffmpeg", "av"))


def write_video(stem: str | Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Write ``frames`` (RGB uint8) to ``stem.mp4`` or ``stem.gif`` and return the path written."""
    import imageio.v3 as iio

    if not frames:
        raise ConfigError(f"{stem}: no frames to write")
    small = [_downscale(f) for f in frames]
    base = Path(stem)
    try:
        base.parent.mkdir(parents=True, exist_ok=True)
        if mp4_available():
            out = base.with_suffix(".mp4")
            iio.imwrite(out, np.stack(small), fps=fps, codec="libx264")
        else:
            out = base.with_suffix(".gif")
            iio.imwrite(out, np.stack(small), extension=".gif", duration=1000.0 / fps, loop=0)
    except OSError as exc:
        raise ConfigError(f"{base}: cannot write the video ({exc.strerror or exc})") from None
    return out


def _downscale(frame: np.ndarray) -> np.ndarray:
    h, w = frame.shape[:2]
    step = max(1, int(np.ceil(max(h, w) / MAX_SIDE)))
    return np.ascontiguousarray(frame[::step, ::step, :3])
