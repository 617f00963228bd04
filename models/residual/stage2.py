"""Stage 2 of ``rule.md`` for the winner: D, E (and A–C again, for the table), the held-out maps and the
unexpected-obstacle run, each beside the heuristic, and the comparison with the heuristic on the held-out maps.

    python models/residual/stage2.py VEHICLE MODEL_ZIP OUT_DIR

Writes ``OUT_DIR/{maps,random_d1,unexpected}.{txt,json}``, path plots in ``OUT_DIR/plots`` and
``OUT_DIR/compare.txt``: per built-in map the two times and their ratio; on the held-out maps the maps only one
finishes, the sign test on the maps both finish in different times, and the median time ratio.
"""

import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

vehicle, model, out = sys.argv[1], sys.argv[2], Path(sys.argv[3])
out.mkdir(parents=True, exist_ok=True)


def evaluate(name: str, extra: list[str]) -> list[dict]:
    cmd = ["demo-rl", "evaluate", "--agent", model, "--compare", "heuristic", "--vehicle", vehicle, "--quiet"]
    cmd += [*extra, "--json", str(out / f"{name}.json")]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    (out / f"{name}.txt").write_text(res.stdout + f"({' '.join(cmd)})\n")
    return json.loads((out / f"{name}.json").read_text())["episodes"]


def sign_test(k: int, n: int) -> float:
    """Two-sided exact binomial test of k successes in n trials at p = 1/2."""
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(k, n - k) + 1)) / 2**n
    return min(1.0, 2 * tail)


def split(eps: list[dict]) -> tuple[dict, dict]:
    mine = {(e["map"], e["seed"], e["episode"]): e for e in eps if e["agent"] != "heuristic"}
    theirs = {(e["map"], e["seed"], e["episode"]): e for e in eps if e["agent"] == "heuristic"}
    return mine, theirs


lines = []
maps = evaluate("maps", ["--maps", "A,B,C,D,E", "--plot", str(out / "plots")])
mine, theirs = split(maps)
faster = strictly = 0
for key in sorted(mine):
    a, h = mine[key], theirs[key]
    ta = f"{a['time_s']:.2f}" if a["success"] else "DNF"
    r = a["time_s"] / h["time_s"] if a["success"] and h["success"] else float("nan")
    faster += int(a["success"] and h["success"] and a["time_s"] <= h["time_s"])
    strictly += int(a["success"] and h["success"] and a["time_s"] < h["time_s"])
    lines.append(
        f"{key[0]}: model {ta} s ({a['collisions']} crashes, ×LB {a['ratio_to_lower_bound']:.2f}), "
        f"heuristic {h['time_s']:.2f} s (×LB {h['ratio_to_lower_bound']:.2f}); ratio {r:.4f}"
    )
lines.append(
    f"built-in maps at or below the heuristic's time: {faster} of {len(mine)}; strictly below: {strictly} "
    "(a correction of exactly 0 would tie on all five)"
)

held = evaluate("random_d1", ["--random", "100", "--difficulty", "1.0", "--seed", "0"])
mine, theirs = split(held)
only_me = sum(mine[k]["success"] and not theirs[k]["success"] for k in mine)
only_h = sum(theirs[k]["success"] and not mine[k]["success"] for k in mine)
both = [k for k in mine if mine[k]["success"] and theirs[k]["success"]]
ratios = [mine[k]["time_s"] / theirs[k]["time_s"] for k in both]
wins = sum(r < 1 for r in ratios)
losses = sum(r > 1 for r in ratios)
succ = sum(e["success"] for e in mine.values())
lines.append(
    f"held-out: model {succ}/{len(mine)} finished, heuristic {sum(e['success'] for e in theirs.values())}; "
    f"only the model {only_me}, only the heuristic {only_h}"
)
lines.append(
    f"held-out, {len(both)} maps both finish: model faster on {wins}, slower on {losses}, equal on "
    f"{len(both) - wins - losses} (sign test p {sign_test(wins, wins + losses):.3g}); median time ratio "
    f"{statistics.median(ratios):.4f}, mean {statistics.fmean(ratios):.4f}"
)
unexp = evaluate("unexpected", ["--maps", "A,B,C,D,E", "--episodes", "3", "--unexpected-obstacles", "2", "--seed", "0"])
mine, theirs = split(unexp)
lines.append(
    f"unexpected obstacles (A–E × 3, 2 obstacles): model {sum(e['success'] for e in mine.values())}/{len(mine)}, "
    f"heuristic {sum(e['success'] for e in theirs.values())}/{len(theirs)}"
)
(out / "compare.txt").write_text("\n".join(lines) + "\n")
print("\n".join(lines))
