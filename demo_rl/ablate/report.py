"""The ablation report: Markdown with PNG plots, from the run folder alone.

Per arm: learning curves (held-out success vs env steps, mean over seeds with a 95 % bootstrap band), env steps
to reach 80 % held-out success, final held-out success, completion times on the named maps, aggregated as IQM
with 95 % stratified-bootstrap intervals, and the probability of improvement of every arm over the baseline
(pure self-training). Every run is listed; nothing is picked.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.ablate.stats import Interval, iqm, probability_of_improvement, stratified_bootstrap_ci
from demo_rl.errors import ConfigError

THRESHOLD = 0.8


def _curve(cell_dir: Path) -> tuple[list[int], list[float]]:
    p = cell_dir / "finetune" / "eval.csv"
    if not p.exists():
        return [], []
    with open(p, newline="") as f:
        rows = list(csv.DictReader(f))
    return [int(r["steps"]) for r in rows], [float(r["success_rate"]) for r in rows]


def collect(runs_dir: Path) -> dict[str, Any]:
    """Everything the report needs, read from ``runs_dir``."""
    spec_path = runs_dir / "pipeline.json"
    if not spec_path.exists():
        raise ConfigError(f"{runs_dir}: not an ablation run folder (no pipeline.json)")
    spec = json.loads(spec_path.read_text())
    arms: dict[str, list[dict[str, Any]]] = {}
    for arm in spec["arms"]:
        rows = []
        for seed in spec["seeds"]:
            d = runs_dir / arm / f"seed_{seed}"
            if not (d / "cell.json").exists():
                continue
            cell = json.loads((d / "cell.json").read_text())
            ev = json.loads((d / "eval.json").read_text())
            steps, succ = _curve(d)
            cell.update({"eval": ev, "curve_steps": steps, "curve_success": succ, "dir": str(d)})
            rows.append(cell)
        arms[arm] = rows
    return {"spec": spec, "arms": arms}


def steps_to_threshold(steps: list[int], succ: list[float], threshold: float = THRESHOLD) -> float:
    """First evaluated step with success ≥ threshold (inf if never)."""
    for s, v in zip(steps, succ, strict=True):
        if v >= threshold:
            return float(s)
    return float("inf")


def summarise(data: dict[str, Any], reps: int = 2000) -> dict[str, Any]:
    """Aggregates with intervals per arm, and probabilities of improvement over the baseline."""
    spec = data["spec"]
    maps = spec["evaluation"]["maps"]
    rng = np.random.default_rng(0)
    out: dict[str, Any] = {}
    for arm, rows in data["arms"].items():
        if not rows:
            continue
        succ = np.array([[r["random_success_rate"]] for r in rows])
        scores = np.array([[r["maps"][m]["score"] for m in maps] for r in rows]) if maps else None
        reach = [steps_to_threshold(r["curve_steps"], r["curve_success"]) for r in rows]
        finite = [x for x in reach if np.isfinite(x)]
        out[arm] = {
            "n": len(rows),
            "held_out_success": stratified_bootstrap_ci(succ, iqm, reps=reps, rng=rng),
            "map_score": stratified_bootstrap_ci(scores, iqm, reps=reps, rng=rng) if scores is not None else None,
            "map_times": {m: float(np.median([r["maps"][m]["time_s"] for r in rows])) for m in maps},
            "map_success": {m: float(np.mean([r["maps"][m]["success"] for r in rows])) for m in maps},
            "steps_to_80": {"reached": len(finite), "iqm": iqm(finite) if finite else float("inf")},
            "_succ": succ,
            "_scores": scores,
        }
    base = spec.get("baseline")
    if base in out:
        for arm, s in out.items():
            if arm == base:
                continue
            s["poi_success"] = probability_of_improvement(s["_succ"], out[base]["_succ"], reps=reps, rng=rng)
            if s["_scores"] is not None:
                s["poi_score"] = probability_of_improvement(s["_scores"], out[base]["_scores"], reps=reps, rng=rng)
    return out


def _plot_curves(data: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    rng = np.random.default_rng(0)
    for arm, rows in data["arms"].items():
        curves = [(r["curve_steps"], r["curve_success"]) for r in rows if r["curve_steps"]]
        if not curves:
            continue
        n = min(len(c[0]) for c in curves)
        steps = np.array(curves[0][0][:n])
        ys = np.array([c[1][:n] for c in curves])
        mean = ys.mean(axis=0)
        lo, hi = [], []
        for j in range(n):
            boots = [ys[rng.integers(0, len(ys), len(ys)), j].mean() for _ in range(500)]
            lo.append(np.quantile(boots, 0.025))
            hi.append(np.quantile(boots, 0.975))
        (line,) = ax.plot(steps, mean, label=f"{arm} (n={len(ys)})")
        ax.fill_between(steps, lo, hi, color=line.get_color(), alpha=0.2)
    ax.axhline(THRESHOLD, color="#999", ls=":", lw=1)
    ax.set_xlabel("env steps")
    ax.set_ylabel("held-out success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("learning curves: mean over seeds, 95% bootstrap band")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def _plot_intervals(summary: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = list(summary)
    fig, axes = plt.subplots(1, 2, figsize=(9, 0.6 * len(arms) + 1.5))
    for ax, key, title in (
        (axes[0], "held_out_success", "held-out success (IQM)"),
        (axes[1], "map_score", "named maps: lower bound / time (IQM)"),
    ):
        for i, arm in enumerate(arms):
            iv: Interval | None = summary[arm][key]
            if iv is None:
                continue
            ax.plot([iv.low, iv.high], [i, i], color="#1e5ac8", lw=4, alpha=0.5)
            ax.plot([iv.estimate], [i], "o", color="#1e5ac8")
        ax.set_yticks(range(len(arms)), arms)
        ax.set_title(title, fontsize=10)
        ax.set_xlim(-0.02, 1.02)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def write_report(runs_dir: str | Path, reps: int = 2000) -> Path:
    """Write ``report.md``, ``curves.png``, ``intervals.png`` and ``summary.json`` into ``runs_dir``."""
    root = Path(runs_dir)
    data = collect(root)
    summary = summarise(data, reps=reps)
    if not summary:
        raise ConfigError(f"{root}: no finished cells to report on")
    _plot_curves(data, root / "curves.png")
    _plot_intervals(summary, root / "intervals.png")
    spec = data["spec"]
    maps = spec["evaluation"]["maps"]
    base = spec.get("baseline")
    lines = [f"# Ablation report: {spec['name']}", ""]
    ev = spec["evaluation"]
    lines += [
        f"Vehicle **{spec['vehicle']}**, {spec['steps']:,} fine-tuning env steps per cell, seeds {spec['seeds']} "
        f"(shared by all arms). Held-out evaluation: {ev['random_maps']} random maps at difficulty "
        f"{ev['difficulty']} from seed {ev['seed']} (training seeds are < 10,000,000), and maps {', '.join(maps)}. "
        f"Aggregates are IQM with 95 % stratified-bootstrap intervals; P(improvement) is over `{base}`.",
        "",
        "![learning curves](curves.png)",
        "",
        "![intervals](intervals.png)",
        "",
        "| arm | runs | held-out success IQM [95% CI] | map score IQM [95% CI] | steps to 80% (IQM; reached) | "
        "P(improve) success | P(improve) map score |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm, s in summary.items():
        st = s["steps_to_80"]
        reach = f"{st['iqm']:,.0f} ({st['reached']}/{s['n']})" if st["reached"] else f"not reached (0/{s['n']})"
        pa = s.get("poi_success")
        pb = s.get("poi_score")
        lines.append(
            f"| {arm} | {s['n']} | {s['held_out_success'].fmt(2)} | "
            f"{s['map_score'].fmt(2) if s['map_score'] else '–'} | {reach} | "
            f"{pa.fmt(2) if pa else '(baseline)' if arm == base else '–'} | {pb.fmt(2) if pb else '–'} |"
        )
    lines += ["", "## Completion times on the named maps (median over seeds, s; 150 = did not finish)", ""]
    lines += ["| arm | " + " | ".join(maps) + " |", "|---|" + "---|" * len(maps)]
    for arm, s in summary.items():
        lines.append(
            f"| {arm} | " + " | ".join(f"{s['map_times'][m]:.1f} ({s['map_success'][m]:.0%})" for m in maps) + " |"
        )
    if spec.get("factorial"):
        lines += _factorial_section(spec, data)
    lines += [
        "",
        "## Every run",
        "",
        "| arm | seed | held-out success | " + " | ".join(maps) + " | wall (s) |",
        "|---|---|---|" + "---|" * len(maps) + "---|",
    ]
    for arm, rows in data["arms"].items():
        for r in rows:
            lines.append(
                f"| {arm} | {r['seed']} | {r['random_success_rate']:.2f} | "
                + " | ".join(f"{r['maps'][m]['time_s']:.1f}" for m in maps)
                + f" | {r['wall_s']:.0f} |"
            )
    (root / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    plain = {
        a: {k: (v.__dict__ if isinstance(v, Interval) else v) for k, v in s.items() if not k.startswith("_")}
        for a, s in summary.items()
    }
    (root / "summary.json").write_text(json.dumps(plain, indent=1, default=str) + "\n")
    return root / "report.md"


def _factorial_section(spec: dict[str, Any], data: dict[str, Any]) -> list[str]:
    from demo_rl.ablate.factorial import Design, main_effects

    fac = spec["factorial"]
    names = fac["factors"]
    matrix = np.array(fac["matrix"], dtype=np.int8)
    design = Design(tuple(names), matrix, {}, fac["resolution"])
    arms = spec["arms"]
    rows = [[r["random_success_rate"] for r in data["arms"][a]] for a in arms]
    n = min(len(r) for r in rows)
    if n == 0:
        return []
    y = np.array([r[:n] for r in rows])
    lines = [
        "",
        f"## Main effects on held-out success (2^(k−p) design, resolution {fac['resolution']})",
        "",
        "| factor | effect (high − low) | 95% CI |",
        "|---|---|---|",
    ]
    for e in main_effects(design, y):
        ci = f"[{e.low:.3f}, {e.high:.3f}]" if np.isfinite(e.low) else "(needs ≥ 2 seeds)"
        lines.append(f"| {e.factor} | {e.effect:+.3f} | {ci} |")
    return lines
