"""Stages 1–3 of ``rule.md``: candidates from ``eval.csv``, then A–C, then val50, for each run folder given.

    python models/car_hold3/followups/ppo/checkpoints.py OUT_DIR RUN_DIR... [--after STEP]

``--after STEP`` keeps only checkpoints past STEP (a continued run's new ones).

Writes ``OUT_DIR/<run>_<step>_{ABC,val50}.{txt,json}`` and ``OUT_DIR/scores.txt`` (the rule's score of every
candidate: val50's mean time with DNF = 150 s).
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

args = sys.argv[1:]
after = 0
if "--after" in args:
    i = args.index("--after")
    after = int(args[i + 1])
    del args[i : i + 2]
out = Path(args[0])
out.mkdir(parents=True, exist_ok=True)


def evaluate(model: Path, name: str, extra: list[str]) -> dict:
    cmd = ["demo-rl", "evaluate", "--agent", str(model), "--vehicle", "car", "--quiet", *extra]
    cmd += ["--json", str(out / f"{name}.json")]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    (out / f"{name}.txt").write_text(res.stdout + f"({' '.join(cmd)})\n")
    return json.loads((out / f"{name}.json").read_text())


scores = []
for run in map(Path, args[1:]):
    with open(run / "eval.csv") as f:
        rows = list(csv.DictReader(f))
    ok = [r for r in rows if float(r["success_rate"]) >= 0.85 and int(r["steps"]) > after]
    ok = sorted(ok, key=lambda r: float(r["mean_time_s"]))[:3]
    for r in ok:
        step = int(r["steps"])
        model = run / "checkpoints" / f"step_{step}.zip"
        name = f"{run.name}_{step}"
        abc = evaluate(model, f"{name}_ABC", ["--maps", "A,B,C"])
        times = {e["map"]: e["time_s"] if e["success"] else None for e in abc["episodes"]}
        line = f"{name}: eval.csv {float(r['success_rate']):.0%} {float(r['mean_time_s']):.2f} s; A–C {times}"
        if all(t is not None for t in times.values()):
            val = evaluate(model, f"{name}_val50", ["--random", "50", "--difficulty", "1.0", "--seed", "10000000"])
            eps = val["episodes"]
            succ = sum(e["success"] for e in eps) / len(eps)
            score = sum(e["time_s"] for e in eps) / len(eps)  # DNF episodes carry the 150 s limit
            crashes = sum(e["collisions"] for e in eps)
            line += f"; val50 {succ:.0%}, score {score:.2f} s, {crashes} crashes"
            scores.append((score, name))
        print(line, flush=True)
        with open(out / "scores.txt", "a") as f:
            f.write(line + "\n")
if scores:
    best = min(scores)
    with open(out / "scores.txt", "a") as f:
        f.write(f"lowest score: {best[1]} ({best[0]:.2f} s)\n")
    print("lowest score:", best)
