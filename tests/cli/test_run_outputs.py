"""``finetune`` and ``pretrain`` say where everything went, and the progress bar says when no episode ended."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from demo_rl.cli.app import main
from demo_rl.pretrain.testing import write_scripted_demos

SMALL_PPO = "ppo: {n_envs: 2, n_steps: 64, batch_size: 64, n_epochs: 1, net_arch: [32, 32]}\n"


def _listed(out: str) -> dict[str, str]:
    """``label → path`` of the indented output lines."""
    return {m[1]: m[2] for m in re.finditer(r"^  ([\w ]+):\s+(\S+)", out, re.MULTILINE)}


def test_finetune_lists_its_outputs_and_the_bar_says_no_episode_finished(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "ft.yaml"
    config.write_text(SMALL_PPO + "checkpoint_every: 128\n", encoding="utf-8")
    run = tmp_path / "run"
    args = ["finetune", "--out", str(run), "--config", str(config), "--steps", "128", "--difficulty", "0.2"]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert f"wrote {run / 'model.zip'} (the final model)" in captured.out
    listed = _listed(captured.out)
    assert listed == {
        "training curve": str(run / "curve.png"),
        "progress": str(run / "progress.csv"),
        "diagnostics": str(run / "diagnostics.json"),
        "TensorBoard logs": f"{run / 'tb'}/",
        "checkpoints": f"{run / 'checkpoints'}/",
        "settings": str(run / "config.json"),
    }
    for path in listed.values():
        assert Path(path.rstrip("/")).exists()
    assert f"tensorboard --logdir {run / 'tb'}" in captured.out
    # 64 steps per env: no episode ended (the stall limit is 160 steps), and the bar says so instead of "nan".
    assert "no episode finished yet" in captured.err and "success nan" not in captured.err


def test_pretrain_lists_its_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    demos = write_scripted_demos(tmp_path / "d.h5", "car", episodes=3, max_steps=60)
    config = tmp_path / "pt.yaml"
    config.write_text(SMALL_PPO + "bc: {epochs: 1, batch_size: 32}\neval_maps: []\n", encoding="utf-8")
    run = tmp_path / "bc"
    assert main(["pretrain", "--demos", str(demos), "--out", str(run), "--config", str(config), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"wrote {run / 'policy.zip'} (the pretrained policy)" in out
    listed = _listed(out)
    assert listed["metrics"] == str(run / "metrics.json") and listed["TensorBoard logs"] == f"{run / 'tb'}/"
    assert listed["progress"] == str(run / "tb" / "progress.csv") and "GAIL reward net" not in listed
    assert all(Path(p.rstrip("/")).exists() for p in listed.values())
