"""The completion-time table printed by ``demo-rl evaluate`` (maps down, agents across, as in the paper's Fig. 1).

Every agent gets four columns: mean completion time (s; a "did not finish" counts as the 150 s limit, and a
map all of whose episodes failed shows ``DNF``), success rate, and the mean ratios of the time to the map's lower
bound (×LB) and to its reference time (×REF: the near-time-optimal line tracked in the env, see
:mod:`demo_rl.reference`) over the finished episodes only: a DNF has no ratio, so a row none of whose episodes
finished shows ``—`` and one where some did not is marked ``*``, and a note under the table says so. Without
references the ×REF column and the ``ref`` column are left out. Random maps are one row
per difficulty, averaged over the maps (the ratio over the maps' finished episodes).
"""

from __future__ import annotations

from collections.abc import Sequence

from demo_rl.evaluate.records import EpisodeRecord, Summary, summaries_by_map, summaries_of_random


def format_table(records: Sequence[EpisodeRecord], agents: Sequence[str]) -> str:
    """The table as text (one line per named map and per group of random maps)."""
    named = [s for s in summaries_by_map(records) if not _is_random(s, records)]
    rows: dict[str, dict[str, Summary]] = {}
    for s in (*named, *summaries_of_random(records)):
        rows.setdefault(s.map, {})[s.agent] = s
    with_ref = any(r.reference_s is not None for r in records)
    width = max([len("map"), *(len(m) for m in rows)])
    cell = 29 if with_ref else 22
    head1 = f"{'':<{width}}  {'bound':>7}" + (f" {'ref':>7}" if with_ref else "")
    head2 = f"{'map':<{width}}  {'(s)':>7}" + (f" {'(s)':>7}" if with_ref else "")
    for a in agents:
        head1 += f" | {a[:cell]:^{cell}}"
        head2 += f" | {'time (s)':>8} {'succ':>5} {'×LB':>6}" + (f" {'×REF':>6}" if with_ref else "")
    lines = [head1, head2, "-" * len(head2)]
    partial = False
    for name, by_agent in rows.items():
        first = next(iter(by_agent.values()))
        line = f"{name:<{width}}  {first.lower_bound_s:>7.2f}"
        if with_ref:
            line += f" {'—' if first.reference_s is None else f'{first.reference_s:.2f}':>7}"
        for a in agents:
            if a not in by_agent:
                line += f" | {'':>{cell}}"
                continue
            s = by_agent[a]
            t = "DNF" if s.success_rate == 0 else f"{s.mean_time_s:.2f}"
            line += f" | {t:>8} {s.success_rate:>5.0%} {_ratio(s, s.ratio_to_lower_bound):>6}"
            if with_ref:
                line += f" {_ratio(s, s.ratio_to_reference):>6}"
            partial = partial or s.finished < s.episodes
        lines.append(line)
    if partial:
        what = "×LB, ×REF" if with_ref else "×LB"
        lines.append(
            f"{what}: mean over the finished episodes only (a DNF has no ratio); — none finished, * some did not"
        )
    return "\n".join(lines)


def _ratio(s: Summary, value: float | None) -> str:
    """A ratio cell: the finished episodes' mean ratio, ``*`` if some did not finish, ``—`` if none did."""
    if value is None:
        return "—"
    return f"{value:.2f}" + ("*" if s.finished < s.episodes else "")


def _is_random(s: Summary, records: Sequence[EpisodeRecord]) -> bool:
    return any(r.map == s.map and r.map_seed is not None for r in records)
