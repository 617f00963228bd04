"""``demo-rl bench eval``: both sides run the same episodes (the timings are benchmarks, not tested)."""

from __future__ import annotations

from demo_rl.bench.eval_speed import run_eval_benchmark


def test_bench_eval_times_a_model_and_a_fresh_policy_on_the_same_episodes() -> None:
    lines: list[str] = []
    rows = run_eval_benchmark("models/car.zip", maps=1, difficulty=0.2, echo=lines.append)
    assert [r.agent for r in rows] == ["car.zip", "fresh PPO policy"]
    assert all(r.episodes == 1 and r.same_outcomes == 1 and r.one_at_a_time_s > 0 < r.batched_s for r in rows)
    assert rows[1].success_rate == 0.0 and rows[1].env_steps == 3000  # the fresh policy drives to the limit
    assert "1 random maps at difficulty 0.2 drawn at reset from seed 20000000" in lines[0]
    assert "one at a time: 1 process; batched: " in lines[1] and "load average" in lines[1]
    assert all("x; success" in line for line in lines[2:])
