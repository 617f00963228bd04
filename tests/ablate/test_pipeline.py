import json
from pathlib import Path

import pytest

from demo_rl.ablate.spec import expand_arms, load_pipeline
from demo_rl.errors import ConfigError

TINY = """
name: tiny
vehicle: car
seeds: [0, 1]
steps: 256
curriculum: pipelines/curricula/car.yaml
demos: [{demos}]
finetune:
  checkpoint_every: 128
  ppo: {{n_envs: 2, n_steps: 64, batch_size: 64, n_epochs: 1, net_arch: [32, 32]}}
pretrain:
  bc: {{epochs: 2, batch_size: 64}}
  eval_maps: []
evaluation: {{maps: [C], random_maps: 2, difficulty: 0.2, seed: 20000000, curve_every: 256, curve_episodes: 2,
             time_limit_s: 10.0}}
arms:
  - {{name: ppo}}
  - {{name: bc-ppo, pretrain: {{method: bc}}}}
"""


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from demo_rl.pretrain.testing import write_scripted_demos

    return write_scripted_demos(tmp_path_factory.mktemp("d") / "car.h5", "car", episodes=4)


@pytest.fixture
def pipeline(tmp_path: Path, demos: Path) -> Path:
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY.format(demos=demos))
    return p


def test_expansion_and_validation(pipeline: Path, tmp_path: Path) -> None:
    pipe = load_pipeline(pipeline)
    assert [a.name for a in expand_arms(pipe)] == ["ppo", "bc-ppo"]
    bad = tmp_path / "bad.yaml"
    bad.write_text(pipeline.read_text().replace("steps: 256", "steps: 256\nstep: 3"))
    with pytest.raises(ConfigError, match="unknown key 'step'"):
        load_pipeline(bad)
    bad.write_text(pipeline.read_text().replace("n_epochs: 1", "n_epoch: 1"))
    with pytest.raises(ConfigError, match="unknown key 'n_epoch'"):
        load_pipeline(bad)
    bad.write_text(pipeline.read_text().replace("seed: 20000000", "seed: 5"))
    with pytest.raises(ConfigError, match="held out"):
        load_pipeline(bad)


def test_factorial_expansion(tmp_path: Path, demos: Path) -> None:
    text = (
        TINY.format(demos=demos).split("arms:")[0]
        + """
factorial:
  resolution: 3
  factors:
    - {name: bc, low: {}, high: {pretrain: {method: bc}}}
    - {name: curriculum, low: {curriculum: null, difficulty: 0.5}, high: {}}
    - {name: lidar, low: {finetune: {observation: {lidar: false}}}, high: {}}
"""
    )
    p = tmp_path / "fac.yaml"
    p.write_text(text)
    arms = expand_arms(load_pipeline(p))
    assert len(arms) == 4  # 2^(3-1)
    names = {a.name for a in arms}
    assert "bc+_curriculum+_lidar+" in names and "bc-_curriculum-_lidar+" in names


def test_dry_run_lists_cells(pipeline: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.app import main

    assert main(["ablate", str(pipeline), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "todo  ppo/seed_0" in out and "4 cells, 4 to run" in out


def test_tiny_ablation_end_to_end_and_resume(pipeline: Path, tmp_path: Path) -> None:
    from demo_rl.ablate.pipeline import ablate

    runs = tmp_path / "runs"
    msgs: list[str] = []
    report = ablate(pipeline, runs, echo=msgs.append)
    assert report is not None and report.exists()
    text = report.read_text()
    assert "| ppo | 2 |" in text and "| bc-ppo | 2 |" in text and "## Every run" in text
    assert (runs / "curves.png").stat().st_size > 1000 and (runs / "intervals.png").exists()
    summary = json.loads((runs / "summary.json").read_text())
    assert "poi_success" in summary["bc-ppo"] and summary["ppo"]["n"] == 2
    # The scripted drivers drove the same maps once (cached), every pretrained arm is set against its clone.
    drivers = json.loads((runs / "drivers.json").read_text())["drivers"]
    assert set(drivers) == {"heuristic", "human-model"}
    assert [r["seed"] for r in drivers["heuristic"]["random"]] == [20000000, 20000001]
    assert "## Fine-tuning against its start" in text and "| bc-ppo | 2 |" in text.split("against its start")[1]
    assert "start" in summary["bc-ppo"] and "start" not in summary["ppo"]
    assert 0.0 <= summary["bc-ppo"]["start"]["p_success"]["estimate"] <= 1.0
    # A second run skips every finished cell.
    msgs.clear()
    ablate(pipeline, runs, echo=msgs.append)
    assert any("0 to run" in m for m in msgs)
    # Delete one cell's marker: only that cell runs again.
    (runs / "ppo" / "seed_1" / "cell.json").unlink()
    msgs.clear()
    ablate(pipeline, runs, echo=msgs.append)
    assert any("1 to run" in m for m in msgs)


def test_ray_backend_runs_a_cell(pipeline: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from demo_rl.ablate.pipeline import ablate

    one = tmp_path / "one.yaml"
    one.write_text(
        pipeline.read_text()
        .replace("seeds: [0, 1]", "seeds: [0]")
        .replace("  - {name: bc-ppo, pretrain: {method: bc}}\n", "")
    )
    report = ablate(one, tmp_path / "ray_runs", backend="ray", workers=1, echo=lambda s: None)
    assert report is not None and (tmp_path / "ray_runs" / "ppo" / "seed_0" / "cell.json").exists()


def test_local_ray_workers_run_at_normal_priority() -> None:
    ray = pytest.importorskip("ray")
    import os

    from demo_rl.ablate.runner import start_local_ray

    start_local_ray(1)
    try:
        niceness = ray.get(ray.remote(num_cpus=1)(lambda: os.nice(0)).remote())
    finally:
        ray.shutdown()
    assert niceness == os.nice(0)  # Ray's default would be 15 more than the driver's


def test_a_failing_cell_does_not_stop_the_others(pipeline: Path, tmp_path: Path) -> None:
    from demo_rl.ablate.pipeline import ablate
    from demo_rl.errors import CellError

    bad = tmp_path / "bad.yaml"
    bad.write_text(
        pipeline.read_text().replace(
            "  - {name: bc-ppo, pretrain: {method: bc}}\n",
            "  - {name: bad, finetune: {regulariser: {kind: kl}}}\n",  # KL needs a pretrained policy: fails at run time
        )
    )
    msgs: list[str] = []
    with pytest.raises(CellError, match=r"2 of 4 cells failed \(bad/seed_0, bad/seed_1\)"):
        ablate(bad, tmp_path / "runs", echo=msgs.append)
    assert any(m.startswith("FAILED bad/seed_0: ConfigError: regulariser.kind = kl") for m in msgs)
    assert all((tmp_path / "runs" / "ppo" / f"seed_{s}" / "cell.json").exists() for s in (0, 1))


def test_pool_workers_get_the_pipeline_not_its_file(pipeline: Path, tmp_path: Path) -> None:
    """Editing or deleting the pipeline file during a run cannot change the cells still to run."""
    from demo_rl.ablate.cell import cells
    from demo_rl.ablate.runner import run_cells

    pipe = load_pipeline(pipeline)
    todo = [c for c in cells(pipe, expand_arms(pipe), tmp_path / "runs") if c.arm.name == "ppo"]
    pipeline.unlink()
    results = run_cells(pipe, todo, workers=2, echo=lambda s: None)
    assert sorted(r["seed"] for r in results) == [0, 1] and all("error" not in r for r in results)


def test_dagger_arms_need_no_demos(pipeline: Path, tmp_path: Path) -> None:
    from demo_rl.ablate.spec import resolve_configs

    text = pipeline.read_text()
    start = text.index("demos: [")
    text = text[:start] + "demos: []" + text[text.index("]", start) + 1 :]
    p = tmp_path / "dagger.yaml"
    p.write_text(
        text.replace("{name: bc-ppo, pretrain: {method: bc}}", "{name: dagger-ppo, pretrain: {method: dagger}}")
    )
    pipe = load_pipeline(p)
    pre, _ = resolve_configs(pipe, expand_arms(pipe)[1], 0)
    assert pre is not None and pre.method == "dagger"
    p.write_text(text)
    with pytest.raises(ConfigError, match="pretrains by bc but the pipeline lists no demos"):
        pipe = load_pipeline(p)
        resolve_configs(pipe, expand_arms(pipe)[1], 0)


def test_a_residual_over_the_clone_is_an_arms_finetune_override(pipeline: Path, tmp_path: Path) -> None:
    from demo_rl.ablate.spec import resolve_configs

    over = "finetune: {residual: {base: init, scale: 0.3}}"
    p = tmp_path / "residual.yaml"
    p.write_text(
        pipeline.read_text().replace(
            "{name: bc-ppo, pretrain: {method: bc}}", f"{{name: bc-residual, pretrain: {{method: bc}}, {over}}}"
        )
    )
    pipe = load_pipeline(p)
    pre, ft = resolve_configs(pipe, expand_arms(pipe)[1], 0)
    assert pre is not None and ft.residual.base == "init" and ft.residual.scale == 0.3
    p.write_text(pipeline.read_text().replace("  - {name: ppo}", f"  - {{name: ppo, {over}}}"))
    with pytest.raises(ConfigError, match=r"arm ppo: residual\.base: init corrects the pretrained policy"):
        pipe = load_pipeline(p)
        resolve_configs(pipe, expand_arms(pipe)[0], 0)


def test_arms_run_their_own_seeds_and_clones_are_scored_before_finetuning(pipeline: Path, tmp_path: Path) -> None:
    from demo_rl.ablate.pipeline import ablate

    text = pipeline.read_text().replace("  - {name: ppo}", "  - {name: ppo, seeds: [1]}")
    p = tmp_path / "fractional.yaml"
    p.write_text(text)
    runs = tmp_path / "runs"
    ablate(p, runs, echo=lambda s: None)
    assert not (runs / "ppo" / "seed_0").exists() and (runs / "ppo" / "seed_1" / "cell.json").exists()
    for s in (0, 1):
        cell = runs / "bc-ppo" / f"seed_{s}"
        start = json.loads((cell / "start_eval.json").read_text())
        end = json.loads((cell / "eval.json").read_text())
        # The clone and the fine-tuned policy drove the same held-out maps.
        assert [r["seed"] for r in start["random"]] == [r["seed"] for r in end["random"]]
        summary = json.loads((cell / "cell.json").read_text())
        assert summary["start_random_success_rate"] == start["random_success_rate"]
    assert not (runs / "ppo" / "seed_1" / "start_eval.json").exists()
    bad = tmp_path / "bad.yaml"
    bad.write_text(pipeline.read_text().replace("  - {name: ppo}", "  - {name: ppo, seeds: [7]}"))
    with pytest.raises(ConfigError, match=r"arm ppo: seeds \[7\] are not among"):
        load_pipeline(bad)
