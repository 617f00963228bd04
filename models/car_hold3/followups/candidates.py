"""Stages 1–3 of `seeds_rule.md` for one DAgger run folder: top-3 rounds, A–C, then val50 for those that qualify.

Usage: python models/car_hold3/followups/candidates.py RUN_DIR OUT_DIR
Writes OUT_DIR/round_R_ac.txt and OUT_DIR/round_R_val50.txt (the evaluate output) and prints a summary line per
candidate. Validation data only: the held-out maps are stage 4, run by hand for the one chosen candidate.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path


def top_rounds(run_dir: Path, k: int = 3) -> list[int]:
    history = json.loads((run_dir / "metrics.json").read_text())["dagger"]["history"]

    def score(row: dict) -> tuple[float, float]:
        t = row["validation_mean_time_s"]
        return (row["validation_success_rate"], -t if t is not None else float("-inf"))

    # DAgger keeps the last of equal scores, so later rounds win ties here too.
    ranked = sorted(history, key=lambda row: (score(row), row["round"]), reverse=True)
    return [row["round"] for row in ranked[:k]]


def evaluate(agent: Path, args: list[str], out: Path) -> str:
    cmd = ["demo-rl", "evaluate", "--agent", str(agent), "--vehicle", "car", *args]
    result = subprocess.run(cmd, capture_output=True, text=True, check=True)
    out.write_text("$ " + " ".join(cmd) + "\n" + result.stdout)
    return result.stdout


def main() -> None:
    run_dir, out_dir = Path(sys.argv[1]), Path(sys.argv[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    for r in top_rounds(run_dir):
        agent = run_dir / "rounds" / f"round_{r}.zip"
        ac = evaluate(agent, ["--maps", "A,B,C", "--quiet"], out_dir / f"round_{r}_ac.txt")
        times = re.findall(r"^([ABC])\s+\S+\s\|\s+(\S+)\s+(\d+)%", ac, flags=re.M)
        finished = all(succ == "100" for _, _, succ in times) and len(times) == 3
        line = f"{run_dir.name} round {r}: A–C " + " / ".join(t if s == "100" else "DNF" for _, t, s in times)
        if finished:
            val = evaluate(
                agent,
                ["--random", "50", "--difficulty", "1.0", "--seed", "10000000", "--quiet"],
                out_dir / f"round_{r}_val50.txt",
            )
            summary = re.search(r"^random\S*\s+\S+\s\|\s+(\S+)\s+(\d+)%", val, flags=re.M)
            line += f"; val50 {summary.group(2)} %, {summary.group(1)} s" if summary else "; val50 ?"
        print(line, flush=True)


if __name__ == "__main__":
    main()
