"""The ablation report: Markdown with PNG plots, from the run folder alone.

Per arm: learning curves (held-out success vs env steps, mean over seeds with a 95 % bootstrap band), env steps
to reach 80 % held-out success, final held-out success, completion times on the named maps, aggregated as IQM
with 95 % stratified-bootstrap intervals, and the probability of improvement of every arm over the baseline
(pure self-training). Every run is listed; nothing is picked.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.ablate.stats import (
    Interval,
    iqm,
    outcome,
    paired_improvement,
    probability_of_improvement,
    stratified_bootstrap_ci,
)
from demo_rl.errors import ConfigError

THRESHOLD = 0.8
DRIVERS = ("heuristic", "human-model")
"""The scripted drivers every arm's times are compared with, on the same evaluation maps."""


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
            start_path = d / "start_eval.json"
            start = json.loads(start_path.read_text()) if start_path.exists() else None
            steps, succ = _curve(d)
            cell.update({"eval": ev, "start_eval": start, "curve_steps": steps, "curve_success": succ, "dir": str(d)})
            rows.append(cell)
        arms[arm] = rows
    return {"spec": spec, "arms": arms}


def driver_results(runs_dir: Path, spec: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The scripted drivers' episodes on the ablation's evaluation maps (run once, cached in ``drivers.json``)."""
    from demo_rl.ablate.cell import evaluate_agent
    from demo_rl.agents import load_agent

    ev = spec["evaluation"]
    key = {k: ev[k] for k in ("maps", "random_maps", "difficulty", "seed", "time_limit_s")}
    key["vehicle"] = spec["vehicle"]
    path = runs_dir / "drivers.json"
    if path.exists():
        cached = json.loads(path.read_text())
        if cached.get("evaluation") == key and set(cached.get("drivers", {})) == set(DRIVERS):
            return dict(cached["drivers"])
    vehicle = spec["vehicle"]

    def driver(name: str) -> Callable[[Any], Any]:
        return lambda env: load_agent(name, vehicle, env)

    out = {
        name: evaluate_agent(
            driver(name),
            vehicle,
            tuple(ev["maps"]),
            ev["random_maps"],
            ev["difficulty"],
            ev["seed"],
            time_limit_s=ev["time_limit_s"],
        )
        for name in DRIVERS
    }
    from demo_rl.runinfo import write_json

    write_json(path, {"evaluation": key, "drivers": out})
    return out


def time_ratio(run: dict[str, Any], ref: dict[str, Any]) -> tuple[float, int]:
    """Geometric mean of ``run``'s time over ``ref``'s on the maps (named and held-out) both finished, and how
    many maps that is (nan, 0 when none)."""
    pairs = [
        (a["time_s"], b["time_s"])
        for key in ("maps", "random")
        for a, b in zip(run[key], ref[key], strict=True)
        if a["success"] and b["success"]
    ]
    if not pairs:
        return float("nan"), 0
    return float(np.exp(np.mean([np.log(a / b) for a, b in pairs]))), len(pairs)


def steps_to_threshold(steps: list[int], succ: list[float], threshold: float = THRESHOLD) -> float:
    """First evaluated step with success ≥ threshold (inf if never)."""
    for s, v in zip(steps, succ, strict=True):
        if v >= threshold:
            return float(s)
    return float("inf")


def summarise(
    data: dict[str, Any], reps: int = 2000, drivers: dict[str, dict[str, Any]] | None = None
) -> dict[str, Any]:
    """Aggregates with intervals per arm, and probabilities of improvement over the baseline; with ``drivers``,
    every run's time against each driver's, and for pretrained arms the fine-tuned policy against its clone."""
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
            "named_finished": float(np.mean([sum(r["maps"][m]["success"] for m in maps) for r in rows])),
            "_succ": succ,
            "_scores": scores,
        }
        for name, ref in (drivers or {}).items():
            ratios = [time_ratio(r["eval"], ref)[0] for r in rows]
            for r, x in zip(rows, ratios, strict=True):
                r[f"x_{name}"] = x
            ok = np.array([[x] for x in ratios if np.isfinite(x)])
            out[arm][f"x_{name}"] = stratified_bootstrap_ci(ok, iqm, reps=reps, rng=rng) if ok.size else None
        starts = [r for r in rows if r.get("start_eval") is not None]
        if starts:
            succ_out, time_out, ratios = [], [], []
            for r in starts:
                before, after = r["start_eval"], r["eval"]
                succ_out.append(outcome(after["random_success_rate"], before["random_success_rate"]))
                ratio, n = time_ratio(after, before)
                r["x_start"], r["n_start"] = ratio, n
                ratios.append(ratio)
                time_out.append(0.5 if n == 0 else outcome(ratio, 1.0, higher_is_better=False))
            out[arm]["start"] = {
                "n": len(starts),
                "clone_success": float(np.mean([r["start_eval"]["random_success_rate"] for r in starts])),
                "success": float(np.mean([r["random_success_rate"] for r in starts])),
                "p_success": paired_improvement(succ_out, reps=reps, rng=rng),
                "time_ratio": float(np.nanmedian(ratios)) if np.isfinite(ratios).any() else float("nan"),
                "p_time": paired_improvement(time_out, reps=reps, rng=rng),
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
    if not any(data["arms"].values()):
        raise ConfigError(f"{root}: no finished cells to report on")
    drivers = driver_results(root, data["spec"])
    summary = summarise(data, reps=reps, drivers=drivers)
    _plot_curves(data, root / "curves.png")
    _plot_intervals(summary, root / "intervals.png")
    spec = data["spec"]
    lines = _aggregate_section(spec, summary)
    lines += _map_times_section(spec["evaluation"]["maps"], summary)
    lines += _start_section(summary)
    if spec.get("factorial"):
        lines += _factorial_section(spec, data)
    lines += _runs_section(spec["evaluation"]["maps"], data)
    (root / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (root / "summary.json").write_text(json.dumps(_summary_json(summary, drivers), indent=1, default=str) + "\n")
    return root / "report.md"


def _aggregate_section(spec: dict[str, Any], summary: dict[str, Any]) -> list[str]:
    """The report's title, what was run and the table of each arm's aggregates against the baseline."""
    maps = spec["evaluation"]["maps"]
    base = spec.get("baseline")
    lines = [f"# Ablation report: {spec['name']}", ""]
    ev = spec["evaluation"]
    lines += [
        f"Vehicle **{spec['vehicle']}**, {spec['steps']:,} fine-tuning env steps per cell, seeds {spec['seeds']} "
        "(seed s: the same training maps in every arm; an arm may run a subset). "
        f"Held-out: {ev['random_maps']} random maps at difficulty "
        f"{ev['difficulty']} from seed {ev['seed']} (training seeds are < 10,000,000), and maps {', '.join(maps)}. "
        f"Aggregates are IQM with 95 % stratified-bootstrap intervals; P(improvement) is over `{base}`. "
        "×heuristic and ×human model: the geometric mean of a run's time over the driver's, on the maps (named "
        "and held-out) both finished.",
        "",
        "![learning curves](curves.png)",
        "",
        "![intervals](intervals.png)",
        "",
        "| arm | runs | held-out success IQM [95% CI] | named maps finished (mean) | ×heuristic IQM [95% CI] | "
        "×human model IQM [95% CI] | map score IQM [95% CI] | steps to 80% (IQM; reached) | "
        "P(improve) success | P(improve) map score |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for arm, s in summary.items():
        st = s["steps_to_80"]
        reach = f"{st['iqm']:,.0f} ({st['reached']}/{s['n']})" if st["reached"] else f"not reached (0/{s['n']})"
        pa = s.get("poi_success")
        pb = s.get("poi_score")
        xs = [s.get(f"x_{d}") for d in DRIVERS]
        lines.append(
            f"| {arm} | {s['n']} | {s['held_out_success'].fmt(2)} | {s['named_finished']:.1f} of {len(maps)} | "
            + " | ".join(x.fmt(2) if x else "–" for x in xs)
            + f" | {s['map_score'].fmt(2) if s['map_score'] else '–'} | {reach} | "
            f"{pa.fmt(2) if pa else '(baseline)' if arm == base else '–'} | {pb.fmt(2) if pb else '–'} |"
        )
    return lines


def _map_times_section(maps: list[str], summary: dict[str, Any]) -> list[str]:
    """Each arm's median completion time and success share on the named maps."""
    lines = ["", "## Completion times on the named maps (median over seeds, s; 150 = did not finish)", ""]
    lines += ["| arm | " + " | ".join(maps) + " |", "|---|" + "---|" * len(maps)]
    for arm, s in summary.items():
        lines.append(
            f"| {arm} | " + " | ".join(f"{s['map_times'][m]:.1f} ({s['map_success'][m]:.0%})" for m in maps) + " |"
        )
    return lines


def _start_section(summary: dict[str, Any]) -> list[str]:
    """The pretrained arms' fine-tuned policies against the clones they started from (nothing without one)."""
    started = {a: s["start"] for a, s in summary.items() if "start" in s}
    if not started:
        return []
    lines = [
        "",
        "## Fine-tuning against its start (the pretrained clone, on the same maps)",
        "",
        "Seed by seed: did the fine-tuned policy finish more held-out maps than the clone it started from, and "
        "was it faster on the maps (named and held-out) both finished? P: the share of seeds that improved "
        "(ties ½), 95 % bootstrap interval over seeds.",
        "",
        "| arm | runs | clone held-out success (mean) | fine-tuned (mean) | P(success improved) | "
        "fine-tuned / clone time (median) | P(faster) |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm, st in started.items():
        lines.append(
            f"| {arm} | {st['n']} | {st['clone_success']:.2f} | {st['success']:.2f} | {st['p_success'].fmt(2)} | "
            f"{st['time_ratio']:.3f} | {st['p_time'].fmt(2)} |"
        )
    return lines


def _runs_section(maps: list[str], data: dict[str, Any]) -> list[str]:
    """Every cell's own results, one row each."""
    lines = [
        "",
        "## Every run",
        "",
        "| arm | seed | clone held-out success | held-out success | ×heuristic | ×human model | "
        + " | ".join(maps)
        + " | wall (s) |",
        "|---|---|---|---|---|---|" + "---|" * len(maps) + "---|",
    ]
    for arm, rows in data["arms"].items():
        for r in rows:
            clone = r.get("start_random_success_rate")
            ratios = " | ".join(f"{r[f'x_{d}']:.2f}" if np.isfinite(r.get(f"x_{d}", np.nan)) else "–" for d in DRIVERS)
            lines.append(
                f"| {arm} | {r['seed']} | {'–' if clone is None else f'{clone:.2f}'} | "
                f"{r['random_success_rate']:.2f} | {ratios} | "
                + " | ".join(f"{r['maps'][m]['time_s']:.1f}" for m in maps)
                + f" | {r['wall_s']:.0f} |"
            )
    return lines


def _plain_value(v: Any) -> Any:
    if isinstance(v, Interval):
        return v.__dict__
    if isinstance(v, dict):
        return {k: _plain_value(x) for k, x in v.items()}
    return v


def _summary_json(summary: dict[str, Any], drivers: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``summary.json``'s content: the arms' aggregates as plain values and the drivers' results."""
    plain = {a: {k: _plain_value(v) for k, v in s.items() if not k.startswith("_")} for a, s in summary.items()}
    plain["_drivers"] = {
        d: {
            "held_out_success": drivers[d]["random_success_rate"],
            "maps": {r["map"]: r["time_s"] for r in drivers[d]["maps"]},
        }
        for d in DRIVERS
    }
    return plain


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
