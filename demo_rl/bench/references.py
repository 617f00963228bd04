"""Per-map reference figures: old and new lower bound, the optimiser's and the tracked time, the heuristic's time,
solve time and iterations (``demo-rl bench references``), and a check that no time beats the bound."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from demo_rl.agents import load_agent
from demo_rl.envs.registration import env_class
from demo_rl.evaluate.rollout import run_episode
from demo_rl.maps.builtin import builtin_map
from demo_rl.maps.generator import generate_map
from demo_rl.maps.model import MazeMap
from demo_rl.planning.lower_bound import bound_breakdown
from demo_rl.reference.build import build_reference, reference_for


@dataclass(frozen=True)
class ReferenceRow:
    """The figures of one map and vehicle (times in s; None: did not finish, or no solve)."""

    map: str
    vehicle: str
    old_bound_s: float
    bound_s: float
    optimiser_s: float | None
    reference_s: float | None
    method: str
    agent_s: dict[str, float | None]
    build_s: float
    ocp_solve_s: float
    iterations: int
    status: str

    def violations(self) -> list[str]:
        """Times below the bound (none expected)."""
        times = {"reference": self.reference_s, **self.agent_s}
        return [
            f"{self.map} {self.vehicle}: {k} {t:.2f} s < bound {self.bound_s:.2f} s"
            for k, t in times.items()
            if t is not None and t < self.bound_s
        ]


def agent_time(spec: str, m: MazeMap, vehicle: str) -> float | None:
    """One episode of agent ``spec`` on ``m`` (seed 0): its time, None if it did not finish."""
    env = env_class(vehicle)(map=m)
    agent = load_agent(spec, vehicle, env)
    roll = run_episode(agent, env, 0)
    env.close()
    return float(roll.info["time_s"]) if roll.info["success"] else None


def reference_row(
    m: MazeMap, vehicle: str, agents: Sequence[str] = ("heuristic",), *, cached: bool = False
) -> ReferenceRow:
    """The figures of ``m`` for ``vehicle`` (the reference built afresh unless ``cached``, and timed)."""
    started = time.perf_counter()
    ref = reference_for(m, vehicle) if cached else build_reference(m, vehicle)
    elapsed = time.perf_counter() - started
    b = bound_breakdown(m, vehicle)
    return ReferenceRow(
        map=m.name,
        vehicle=vehicle,
        old_bound_s=b.straight_s,
        bound_s=b.bound_s,
        optimiser_s=ref.optimiser_s,
        reference_s=ref.reference_s,
        method=ref.method,
        agent_s={a: agent_time(a, m, vehicle) for a in agents},
        build_s=elapsed if not cached else ref.solve_s,
        ocp_solve_s=ref.ocp_solve_s,
        iterations=ref.iterations,
        status=ref.status,
    )


def benchmark_maps(vehicle: str, builtin: bool, random_maps: int, difficulty: float, seed: int) -> list[MazeMap]:
    """A–E (if ``builtin``) and ``random_maps`` evaluation random maps (seeds as ``demo-rl evaluate --random``)."""
    from demo_rl.evaluate.evaluation import random_map_seed

    maps = [builtin_map(n) for n in "ABCDE"] if builtin else []
    maps += [generate_map(random_map_seed(seed, i), difficulty, vehicle) for i in range(random_maps)]
    return maps


def _fmt(t: float | None) -> str:
    return "DNF" if t is None else f"{t:.2f}"


def format_rows(rows: Sequence[ReferenceRow]) -> str:
    """A Markdown table of the rows."""
    agents = list(rows[0].agent_s) if rows else []
    head = [
        "map",
        "vehicle",
        "old bound",
        "new bound",
        "optimiser",
        "reference (tracked)",
        "line",
        *agents,
        "build s",
        "IPOPT s",
        "iterations",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            r.map,
            r.vehicle,
            f"{r.old_bound_s:.2f}",
            f"{r.bound_s:.2f}",
            _fmt(r.optimiser_s),
            _fmt(r.reference_s),
            r.method,
            *(_fmt(r.agent_s[a]) for a in agents),
            f"{r.build_s:.1f}",
            f"{r.ocp_solve_s:.1f}",
            str(r.iterations),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_reference_benchmark(
    vehicles: Sequence[str],
    *,
    builtin: bool = True,
    random_maps: int = 0,
    difficulty: float = 1.0,
    seed: int = 0,
    agents: Sequence[str] = ("heuristic",),
    echo: Callable[[str], None] = print,
) -> list[ReferenceRow]:
    """Build and time the references of the maps, print the table and any time below the bound."""
    rows = []
    for vehicle in vehicles:
        for m in benchmark_maps(vehicle, builtin, random_maps, difficulty, seed):
            rows.append(reference_row(m, vehicle, agents))
    echo(format_rows(rows))
    bad = [v for r in rows for v in r.violations()]
    fell_back = [f"{r.map} {r.vehicle}: {r.status}" for r in rows if r.method != "ocp"]
    echo(f"\n{len(rows)} maps; times below the bound: {len(bad)}" + "".join(f"\n  {b}" for b in bad))
    if fell_back:
        echo("profile line used on:" + "".join(f"\n  {f}" for f in fell_back))
    return rows
