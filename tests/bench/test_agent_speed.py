"""``demo-rl bench agents``: every shipped agent is timed, and acts well inside the 50 ms tick."""

from __future__ import annotations

import pytest

from demo_rl.bench.agent_speed import SHIPPED_AGENTS, TICK_MS
from demo_rl.cli.app import main


def test_bench_agents_times_every_shipped_agent(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "agents", "--steps", "30", "--maps", "C"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines()[2:]]
    assert len(rows) == len(SHIPPED_AGENTS)
    for (spec, _vehicle), row in zip(SHIPPED_AGENTS, rows, strict=True):
        assert row[0] == (spec if spec != "heuristic" else "heuristic"), row
        act_mean = float(row[-5])
        assert 0.0 < act_mean < TICK_MS / 4, row  # four steps fit a tick (4x playback)
