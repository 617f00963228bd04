"""``demo-rl train RECIPE``: one command from demos to a model, the same as the ablation cell it stands for."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

TINY = """
vehicle: car
seed: 0
steps: 256
curriculum: pipelines/curricula/car.yaml
demos: [{demos}]
pretrain: {{method: bc, bc: {{epochs: 2, batch_size: 64}}, eval_maps: []}}
finetune:
  checkpoint_every: 128
  observation: {{standstill_time: true}}
  ppo: {{n_envs: 2, n_steps: 64, batch_size: 64, n_epochs: 1, net_arch: [32, 32]}}
evaluation: {{maps: [C], random_maps: 2, difficulty: 0.2, seed: 20000000, curve_every: 256, curve_episodes: 2,
             time_limit_s: 10.0}}
"""


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from demo_rl.pretrain.testing import write_scripted_demos

    return write_scripted_demos(tmp_path_factory.mktemp("d") / "car.h5", "car", episodes=4)


@pytest.fixture
def recipe(tmp_path: Path, demos: Path) -> Path:
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY.format(demos=demos))
    return p


def test_train_runs_the_recipe_like_its_ablation_cell(
    recipe: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from demo_rl.ablate.pipeline import ablate
    from demo_rl.cli.app import main
    from demo_rl.policies.ensemble import load_model
    from demo_rl.policies.loader import load_policy

    run = tmp_path / "run"
    assert main(["train", str(recipe), "--out", str(run)]) == 0
    out = capsys.readouterr().out
    assert f"{run}/model.zip: held-out success clone" in out and "C " in out
    model = load_model(run)  # the run folder is an agent for evaluate, watch, finetune --init
    assert model.card.observation.standstill_time
    assert (run / "start_eval.json").exists() and (run / "pretrain" / "policy.zip").exists()
    # The same settings as an ablation arm give the same policy, weight for weight.
    pipe = tmp_path / "pipe.yaml"
    pipe.write_text(
        recipe.read_text()
        .replace("seed: 0\n", "seeds: [0]\nname: same\n")
        .replace("pretrain: {method: bc, ", "pretrain: {")
        .replace("evaluation:", "arms: [{name: bc-ppo, pretrain: {method: bc}}]\nevaluation:")
    )
    ablate(pipe, tmp_path / "abl", echo=lambda s: None)
    cell = load_policy(tmp_path / "abl" / "bc-ppo" / "seed_0" / "finetune" / "model.zip")
    import torch as th

    for a, b in zip(model.policy.state_dict().values(), cell.policy.state_dict().values(), strict=True):
        assert th.equal(a, b)
    # A rerun finds the run finished; another recipe into the same folder is refused in one line.
    assert main(["train", str(recipe), "--out", str(run)]) == 0
    assert main(["train", str(recipe), "--out", str(run), "--seed", "1"]) == 1
    err = capsys.readouterr().err
    assert "holds a run of a different recipe" in err and "Traceback" not in err
    summary = json.loads((run / "cell.json").read_text())
    assert set(summary["maps"]) == {"C"}


def test_recipe_errors_are_one_line(recipe: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.app import main

    bad = tmp_path / "bad.yaml"
    bad.write_text(recipe.read_text().replace("steps: 256", "steps: 256\nstepz: 3"))
    assert main(["train", str(bad), "--out", str(tmp_path / "r")]) == 1
    assert "unknown key 'stepz'" in capsys.readouterr().err
    bad.write_text(recipe.read_text().replace("pretrain: {method: bc, ", "pretrain: {"))
    assert main(["train", str(bad), "--out", str(tmp_path / "r")]) == 1
    assert "pretrain needs a method" in capsys.readouterr().err
    full = tmp_path / "full"
    full.mkdir()
    (full / "x.txt").write_text("mine")
    assert main(["train", str(recipe), "--out", str(full)]) == 1
    assert "not empty" in capsys.readouterr().err and (full / "x.txt").read_text() == "mine"
