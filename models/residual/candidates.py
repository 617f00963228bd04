"""Stage 1 of ``rule.md``: every checkpoint of a run (and its final model) on A–C and val50, and the heuristic.

    python models/residual/candidates.py VEHICLE RUN_DIR OUT_DIR

Writes ``OUT_DIR/<name>_{ABC,val50}.{txt,json}`` and appends to ``OUT_DIR/scores.txt`` one line per candidate
(A–C times, val50 success, the rule's score: val50's mean time with DNF = 150 s, crashes), then the winner.
Candidates already in ``scores.txt`` are skipped, so the script can run again while a run goes on.
"""

import json
import subprocess
import sys
from pathlib import Path

vehicle, run, out = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
out.mkdir(parents=True, exist_ok=True)
scores_file = out / "scores.txt"
done = scores_file.read_text() if scores_file.exists() else ""


def evaluate(agent: str, name: str, extra: list[str]) -> dict:
    cmd = ["demo-rl", "evaluate", "--agent", agent, "--vehicle", vehicle, "--quiet", *extra]
    cmd += ["--json", str(out / f"{name}.json")]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    (out / f"{name}.txt").write_text(res.stdout + f"({' '.join(cmd)})\n")
    return json.loads((out / f"{name}.json").read_text())


def candidate(agent: str, name: str) -> None:
    if f"{name}:" in done:
        return
    abc = evaluate(agent, f"{name}_ABC", ["--maps", "A,B,C"])
    times = {e["map"]: e["time_s"] if e["success"] else None for e in abc["episodes"]}
    val = evaluate(agent, f"{name}_val50", ["--random", "50", "--difficulty", "1.0", "--seed", "10000000"])
    eps = val["episodes"]
    succ = sum(e["success"] for e in eps) / len(eps)
    score = sum(e["time_s"] for e in eps) / len(eps)  # DNF episodes carry the 150 s limit
    crashes = sum(e["collisions"] for e in eps)
    eligible = all(t is not None for t in times.values()) and succ >= 0.96
    line = f"{name}: A–C {times}; val50 {succ:.0%}, score {score:.3f} s, {crashes} crashes; eligible {eligible}"
    print(line, flush=True)
    with open(scores_file, "a") as f:
        f.write(line + "\n")
    with open(out / "scores.jsonl", "a") as f:
        f.write(json.dumps({"name": name, "abc": times, "val50": succ, "score": score, "eligible": eligible}) + "\n")


candidate("heuristic", "heuristic")
steps = sorted(int(p.stem.split("_")[1]) for p in (run / "checkpoints").glob("step_*.zip"))
for step in steps:
    candidate(str(run / "checkpoints" / f"step_{step}.zip"), f"step_{step}")
if (run / "model.zip").exists():
    candidate(str(run / "model.zip"), "final")
rows = [json.loads(line) for line in (out / "scores.jsonl").read_text().splitlines()]
heuristic = next(r for r in rows if r["name"] == "heuristic")
eligible = [r for r in rows if r["name"] != "heuristic" and r["eligible"]]
order = {r["name"]: i for i, r in enumerate(rows)}  # checkpoints in step order, the final model last
if eligible:
    best = min(eligible, key=lambda r: (r["score"], order[r["name"]]))
    beats = best["score"] < heuristic["score"]
    print(
        f"winner so far: {best['name']} (score {best['score']:.3f} s; heuristic {heuristic['score']:.3f} s; "
        f"beats the heuristic: {beats})"
    )
