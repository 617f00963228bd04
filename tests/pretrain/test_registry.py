"""The pretraining methods' registry: a toy method registered in one line runs through ``pretrain`` and an
ablation's dry run; ``--method``'s choices are the registry's; ``--out`` refuses an unrelated non-empty folder."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from demo_rl.cli.app import main
from demo_rl.config import to_dict
from demo_rl.errors import ConfigError
from demo_rl.finetune.config import PPOConfig
from demo_rl.pretrain.base import Prepared, PretrainMethod, RunContext
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.pretrain.methods import get_method, method_names, register, unregister
from demo_rl.pretrain.run import pretrain

SMALL = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=1, net_arch=(16, 16))


class Constant(PretrainMethod):
    """A toy method: no demos; the policy's action bias set to a constant (throttle 0.5, no steering)."""

    name = "constant"
    summary = "a constant action (a test's toy method)"
    needs_demos = False

    def train(self, model: Any, venv: Any, prep: Prepared, ctx: RunContext) -> dict[str, Any]:
        import torch as th

        with th.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.copy_(th.tensor([0.5, 0.0]))
        return {"constant": {"bias": [0.5, 0.0], "episodes_seen": len(prep.data.trajs)}}


@pytest.fixture
def toy() -> Iterator[PretrainMethod]:
    method = register(Constant())
    try:
        yield method
    finally:
        unregister(Constant.name)


def test_a_registered_method_runs_through_pretrain(toy: PretrainMethod, tmp_path: Path) -> None:
    from demo_rl.policies.loader import load_policy

    cfg = PretrainConfig(method="constant", ppo=SMALL, eval_maps=("C",))
    lines: list[str] = []
    path = pretrain(cfg, [], tmp_path / "run", progress_bar=False, echo=lines.append)
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert (meta["method"], meta["method_summary"]) == ("constant", toy.summary)
    assert metrics["method"] == "constant" and metrics["constant"]["episodes_seen"] == 0
    assert [r["map"] for r in metrics["validation_maps"]["episodes"]] == ["C"]
    assert lines[-1].startswith("validation maps: C ")
    loaded = load_policy(path)
    action, _ = loaded.predict(np.zeros(loaded.observation_space.shape, np.float32), deterministic=True)
    assert np.allclose(action, [0.5, 0.0])
    assert loaded.card.recipe["method"] == "constant"


def test_a_registered_method_is_an_ablation_arm(toy: PretrainMethod, tmp_path: Path) -> None:
    from demo_rl.ablate.pipeline import ablate

    text = """
name: toy
vehicle: car
seeds: [0]
steps: 256
evaluation: {maps: [C], random_maps: 1, seed: 20000000}
arms:
  - {name: ppo}
  - {name: constant-ppo, pretrain: {method: constant}}
"""
    spec = tmp_path / "toy.yaml"
    spec.write_text(text)
    lines: list[str] = []
    assert ablate(spec, tmp_path / "out", dry_run=True, echo=lines.append) is None
    assert any("constant-ppo/seed_0" in line and "pretrain constant" in line for line in lines), lines
    unregister(Constant.name)
    with pytest.raises(ConfigError, match="unknown pretraining method 'constant'"):
        ablate(spec, tmp_path / "out", dry_run=True, echo=lines.append)
    register(Constant())  # the fixture removes it again


def test_cli_choices_and_errors_come_from_the_registry(capsys: pytest.CaptureFixture[str]) -> None:
    from demo_rl.cli.pretrain import Method

    assert [m.value for m in Method] == list(method_names()) == ["bc", "gail", "bc+gail", "dagger", "hg-dagger"]
    with pytest.raises(ConfigError, match="already registered"):
        register(get_method("bc"))
    assert main(["pretrain", "--method", "nope", "--out", "x"]) == 1  # one error line, exit 1
    assert "'nope' is not one of 'bc', 'gail', 'bc+gail', 'dagger', 'hg-dagger'" in " ".join(
        capsys.readouterr().err.split()
    ).replace("│ ", "")
    with pytest.raises(ConfigError, match=r"unknown pretraining method 'nope' \(known: bc, gail"):
        pretrain(PretrainConfig(method="nope"), [], "unused")


def test_out_into_an_unrelated_non_empty_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], toy: PretrainMethod
) -> None:
    from demo_rl.pretrain.testing import write_scripted_demos

    demos = write_scripted_demos(tmp_path / "car.h5", "car", episodes=2)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    code = main(["pretrain", "--method", "bc", "--demos", str(demos), "--out", str(busy), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1, err
    assert err[0] == f"error: {busy} is not empty and holds no pretraining run of this config; choose another --out"
    assert sorted(p.name for p in busy.iterdir()) == ["notes.txt"]
    # A folder left by an interrupted run of the same config is written over (as before); another config is not.
    cfg = PretrainConfig(method="constant", ppo=SMALL, eval_maps=())
    again = tmp_path / "again"
    again.mkdir()
    (again / "config.json").write_text(json.dumps(to_dict(cfg)))
    (again / "tb").mkdir()
    assert pretrain(cfg, [], again, progress_bar=False, echo=lambda s: None).exists()
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.json").write_text(json.dumps(to_dict(PretrainConfig(method="constant", seed=3))))
    with pytest.raises(ConfigError, match="holds no pretraining run of this config"):
        pretrain(cfg, [], other, progress_bar=False, echo=lambda s: None)
    with pytest.raises(ConfigError, match="already holds a pretrained policy"):
        pretrain(cfg, [], again, progress_bar=False, echo=lambda s: None)
