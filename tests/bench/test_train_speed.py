import torch

from demo_rl.bench.train_speed import run_train_benchmark


def test_train_benchmark_measures_both_configurations_and_their_learning() -> None:
    lines: list[str] = []
    r = run_train_benchmark(
        steps=2048, repeats=1, difficulty=0.0, learning_steps=2048, learning_seeds=1, eval_episodes=1, echo=lines.append
    )
    assert {"sb3-default", "demo-rl"} <= set(r["steps_per_s"]) and min(r["steps_per_s"].values()) > 0
    if torch.get_num_threads() > 1:  # SB3's defaults on one thread as well, and demo-rl's ratio to that
        assert r["ratio_one_thread"] == r["steps_per_s"]["demo-rl"] / r["steps_per_s"]["sb3-default/1-thread"]
    assert r["ratio"] == r["steps_per_s"]["demo-rl"] / r["steps_per_s"]["sb3-default"]
    assert set(r["learning"]) == {"sb3-default", "demo-rl", "sb3-default+shaping"}
    for v in r["learning"].values():
        assert len(v["success"]) == 1 and len(v["wall_s"]) == 1 and 0.0 <= v["mean_success"] <= 1.0
    assert any(line.startswith("  ratio:") for line in lines) and any("seeds 0..0" in line for line in lines)
