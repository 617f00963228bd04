"""Draw `curve.png`: the members' DAgger validation success and mean time per round, from their metrics.json.

Usage: python models/car_ensemble/curve.py (reads models/car_hold3/followups/seeds/seed{3..6}/metrics.json).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).parent
SEEDS = Path(__file__).parents[1] / "car_hold3" / "followups" / "seeds"


def main() -> None:
    fig, (ax_s, ax_t) = plt.subplots(1, 2, figsize=(10, 3.8))
    for seed in (3, 4, 5, 6):
        metrics = json.loads((SEEDS / f"seed{seed}" / "metrics.json").read_text())["dagger"]
        rows = metrics["history"]
        rounds = [r["round"] for r in rows]
        success = [100 * r["validation_success_rate"] for r in rows]
        (line,) = ax_s.plot(rounds, success, marker="o", label=f"seed {seed}")
        kept = metrics["best_round"]
        ax_s.plot([kept], [100 * rows[kept]["validation_success_rate"]], "*", ms=14, color=line.get_color())
        ax_t.plot(rounds, [r["validation_mean_time_s"] for r in rows], marker="o", color=line.get_color())
    ax_s.set(xlabel="DAgger round", ylabel="validation success (%)", title="members: 50 validation maps, 20 s stall")
    ax_t.set(xlabel="DAgger round", ylabel="mean time of finished maps (s)", title="members: mean time")
    ax_s.legend(title="★ kept round", fontsize=8)
    for ax in (ax_s, ax_t):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "curve.png", dpi=110)


if __name__ == "__main__":
    main()
