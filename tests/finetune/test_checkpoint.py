"""Checkpoints hold no pickle; an older demo-rl's (SB3 pickles) and damaged ones are refused with one line."""

import base64
import json
import pickle
import zipfile
from pathlib import Path

import pytest
import torch as th

from demo_rl.cli.app import main
from demo_rl.errors import ModelError
from demo_rl.finetune.checkpoint import FORMAT, latest_checkpoint
from demo_rl.finetune.config import FinetuneConfig, PPOConfig
from demo_rl.finetune.curriculum import Curriculum
from demo_rl.finetune.train import finetune
from demo_rl.policies.loader import load_policy

TINY = PPOConfig(n_envs=2, n_steps=32, batch_size=32, n_epochs=1, net_arch=(16, 16))


class _Evil:
    """Unpickling it creates ``path``."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (str(self.path), "w"))


def plant_sb3_checkpoint(ck_dir: Path, step: int, marker: Path) -> None:
    """An older demo-rl's checkpoint pair: an SB3 zip whose ``data`` holds a pickled ``lr_schedule`` that would
    create ``marker`` when loaded with ``PPO.load``, and its state without ``format``."""
    ck_dir.mkdir(parents=True, exist_ok=True)
    blob = base64.b64encode(pickle.dumps(_Evil(marker))).decode()
    data = {"num_timesteps": step, "lr_schedule": {":type:": "<class 'function'>", ":serialized:": blob}}
    with zipfile.ZipFile(ck_dir / f"step_{step}.zip", "w") as zf:
        zf.writestr("data", json.dumps(data))
        zf.writestr("policy.pth", pickle.dumps(_Evil(marker)))
    (ck_dir / f"step_{step}.json").write_text(json.dumps({"steps": step, "rng": {}, "curriculum": {}}))


def test_a_checkpoint_is_a_model_zip_without_pickles_and_its_state_is_json(tmp_path: Path) -> None:
    cfg = FinetuneConfig(steps=64, seed=1, ppo=TINY, checkpoint_every=64)
    finetune(cfg, Curriculum.single(0.0), tmp_path / "run", progress_bar=False, echo=lambda s: None)
    ck = tmp_path / "run" / "checkpoints"
    with zipfile.ZipFile(ck / "step_64.zip") as zf:
        assert sorted(zf.namelist()) == ["card.json", "policy.optimizer.pth", "policy.pth"]  # no SB3 "data"
        for name in ("policy.pth", "policy.optimizer.pth"):
            import io

            th.load(io.BytesIO(zf.read(name)), weights_only=True)
    assert load_policy(ck / "step_64.zip").card.recipe["steps"] == 64  # it loads like any agent
    state = json.loads((ck / "step_64.json").read_text())
    assert state["format"] == FORMAT and state["config"]["steps"] == 64
    assert state["model"]["num_timesteps"] == 64 and state["model"]["n_updates"] == 1
    assert set(state["rng"]) >= {"python", "numpy", "torch", "envs", "lesson_rngs", "reg_gen"}


def test_a_planted_pickle_checkpoint_is_refused_by_finetune_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run, marker = tmp_path / "run", tmp_path / "pwned"
    cfg = FinetuneConfig(steps=64, seed=1, ppo=TINY, checkpoint_every=64)
    finetune(cfg, Curriculum.single(0.0), run, progress_bar=False, echo=lambda s: None)
    (run / "model.zip").unlink()
    for p in (run / "checkpoints").iterdir():
        p.unlink()
    plant_sb3_checkpoint(run / "checkpoints", 64, marker)
    capsys.readouterr()
    assert main(["finetune", "--out", str(run), "--resume"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "older demo-rl" in err and "step_64.zip" in err, err
    assert not marker.exists()
    with pytest.raises(ModelError, match="older demo-rl"):
        latest_checkpoint(run)
    assert not marker.exists()


def test_a_damaged_checkpoint_state_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    cfg = FinetuneConfig(steps=64, seed=1, ppo=TINY, checkpoint_every=64)
    finetune(cfg, Curriculum.single(0.0), run, progress_bar=False, echo=lambda s: None)
    (run / "model.zip").unlink()
    state_path = run / "checkpoints" / "step_64.json"
    for text in ("{not json", "[" * 100_000, json.dumps({"format": FORMAT, "model": {}})):
        state_path.write_text(text)
        assert main(["finetune", "--out", str(run), "--resume"]) == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "step_64.json" in err, err


PIPE = """
name: planted
vehicle: car
seeds: [0]
steps: 64
curriculum: pipelines/curricula/car.yaml
demos: [{demos}]
finetune:
  checkpoint_every: 64
  ppo: {{n_envs: 2, n_steps: 32, batch_size: 32, n_epochs: 1, net_arch: [16, 16]}}
evaluation: {{maps: [C], random_maps: 1, difficulty: 0.2, seed: 20000000, time_limit_s: 5.0}}
arms:
  - {{name: ppo}}
"""


def test_a_planted_pickle_checkpoint_is_refused_by_an_ablation_cells_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from demo_rl.pretrain.testing import write_scripted_demos

    demos = write_scripted_demos(tmp_path / "car.h5", "car", episodes=2)
    pipe = tmp_path / "p.yaml"
    pipe.write_text(PIPE.format(demos=demos))
    runs, marker = tmp_path / "runs", tmp_path / "pwned"
    plant_sb3_checkpoint(runs / "ppo" / "seed_0" / "finetune" / "checkpoints", 64, marker)
    assert main(["ablate", str(pipe), "--out", str(runs)]) == 1
    out = capsys.readouterr()
    assert "FAILED ppo/seed_0" in out.out and "older demo-rl" in out.out, out
    assert not marker.exists()
    assert not (runs / "ppo" / "seed_0" / "cell.json").exists()
