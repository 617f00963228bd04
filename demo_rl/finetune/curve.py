"""The training curve of a run: success rate and episode time against env steps, lessons shaded."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any


def plot_progress(progress_csv: str | Path, out: str | Path, title: str | None = None) -> Path:
    """Draw progress.csv to a PNG."""
    import matplotlib.pyplot as plt

    fig = progress_figure(progress_csv, title)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return Path(out)


def progress_figure(progress_csv: str | Path, title: str | None = None) -> Any:
    """The matplotlib figure of :func:`plot_progress` (the legend sits below the axes, clear of the curves)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(progress_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    steps = [int(r["steps"]) for r in rows]
    succ = [float(r["success_rate"]) for r in rows]
    tim = [float(r["episode_time_s"]) for r in rows]
    lesson = [int(r["lesson"]) for r in rows]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(steps, succ, color="#1e5ac8", label="success rate (last 100 episodes)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax2 = ax.twinx()
    ax2.plot(steps, tim, color="#d07828", alpha=0.7, label="episode time (s)")
    ax2.set_ylabel("episode time (s, 150 = did not finish)")
    changes = [i for i in range(1, len(lesson)) if lesson[i] != lesson[i - 1]]
    for i in changes:
        ax.axvline(steps[i], color="#888", ls=":", lw=1)
        ax.text(steps[i], 1.0, f" {rows[i]['lesson_name']}", fontsize=7, va="top", color="#555")
    ax.set_title(title or f"training curve: {Path(progress_csv).parent.name}")
    lines = ax.get_lines()[:1] + ax2.get_lines()[:1]
    # Below the axes, never over the curves (inside, any corner can hide the success line).
    fig.legend(lines, [str(ln.get_label()) for ln in lines], loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
    return fig
