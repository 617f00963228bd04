"""The training curve's legend sits clear of the curves (it used to cover the success line)."""

from __future__ import annotations

import csv
from pathlib import Path

from demo_rl.finetune.curve import plot_progress, progress_figure


def _progress_csv(path: Path) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, ["steps", "success_rate", "episode_time_s", "lesson", "lesson_name"])
        w.writeheader()
        for i in range(40):  # the success line rises through the middle right, where the legend used to sit
            w.writerow(
                {"steps": i * 1000, "success_rate": min(1.0, i / 30), "episode_time_s": 150 - 3 * i,
                 "lesson": i // 20, "lesson_name": f"lesson {i // 20}"}
            )  # fmt: skip
    return path


def test_the_legend_is_outside_the_axes(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = progress_figure(_progress_csv(tmp_path / "progress.csv"))
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        (legend,) = fig.legends
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent(renderer))
        assert {t.get_text() for t in legend.get_texts()} == {"success rate (last 100 episodes)", "episode time (s)"}
    finally:
        plt.close(fig)
    assert plot_progress(tmp_path / "progress.csv", tmp_path / "curve.png").stat().st_size > 1000
