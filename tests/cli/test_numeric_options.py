"""Numeric options and config values out of range: a one-line error naming them, exit 1, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from demo_rl.cli.app import main
from demo_rl.errors import ConfigError


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--steps", "-5"], "error: --steps must be at least 1, got -5"),
        (["--steps", "0"], "error: --steps must be at least 1, got 0"),
        (["--n-envs", "0"], "error: --n-envs must be at least 1, got 0"),
        (["--seed", "-1"], "error: seed must be ≥ 0, got -1"),
        (["--difficulty", "1.5"], "error: --difficulty must be in [0, 1], got 1.5"),
        (["--max-minutes", "0"], "error: --max-minutes must be a positive number, got 0"),
    ],
)
def test_finetune_rejects_bad_numbers_before_writing(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["finetune", "--out", str(out), "--no-progress", *args]) == 1
    assert _one_line_error(capsys) == message
    assert not out.exists()


@pytest.mark.parametrize(
    ("yaml", "message"),
    [
        ("steps: 0\n", "error: steps must be at least 1, got 0"),
        ("ppo: {n_envs: 0}\n", "error: ppo.n_envs must be at least 1, got 0"),
        ("checkpoint_every: 0\n", "error: checkpoint_every must be at least 1, got 0"),
    ],
)
def test_finetune_config_file_values_are_checked_too(
    yaml: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "ft.yaml"
    config.write_text(yaml, encoding="utf-8")
    out = tmp_path / "run"
    assert main(["finetune", "--out", str(out), "--config", str(config), "--no-progress"]) == 1
    assert _one_line_error(capsys) == message
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--method", "gail", "--gail-steps", "0"], "error: --gail-steps must be at least 1, got 0"),
        (["--method", "gail", "--gail-steps", "-3"], "error: --gail-steps must be at least 1, got -3"),
        (["--seed", "-2"], "error: seed must be ≥ 0, got -2"),
    ],
)
def test_pretrain_rejects_bad_numbers_before_writing(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["pretrain", "--out", str(out), "--no-progress", *args]) == 1
    assert _one_line_error(capsys) == message
    assert not out.exists()


def test_pretrain_config_file_gail_budget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "pt.yaml"
    config.write_text("gail: {total_timesteps: 0}\n", encoding="utf-8")
    assert main(["pretrain", "--out", str(tmp_path / "r"), "--method", "gail", "--config", str(config)]) == 1
    assert _one_line_error(capsys) == "error: gail.total_timesteps must be at least 1, got 0"


def test_ablate_workers_and_pipeline_numbers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ablate", "pipelines/ablations/car.yaml", "--workers", "0", "--out", str(tmp_path / "a")]) == 1
    assert _one_line_error(capsys) == "error: --workers must be at least 1, got 0"
    assert not (tmp_path / "a").exists()
    for body, message in (
        ("steps: 0", "steps must be at least 1, got 0"),
        ("evaluation: {curve_episodes: 0}", "evaluation.curve_episodes must be at least 1, got 0"),
        ("evaluation: {random_maps: -1}", "evaluation.random_maps must be at least 0, got -1"),
        ("seeds: [-1, 0]", "seeds must be ≥ 0, got -1"),
    ):
        pipeline = tmp_path / "p.yaml"
        pipeline.write_text(f"name: p\narms: [{{name: ppo}}]\n{body}\n", encoding="utf-8")
        assert main(["ablate", str(pipeline), "--dry-run"]) == 1
        assert _one_line_error(capsys).endswith(message)


def test_the_config_classes_check_their_budgets() -> None:
    from demo_rl.finetune.config import FinetuneConfig
    from demo_rl.pretrain.config import GAILConfig

    with pytest.raises(ConfigError, match="steps must be at least 1, got -5"):
        FinetuneConfig(steps=-5)
    with pytest.raises(ConfigError, match=r"gail\.demo_batch_size must be at least 1"):
        GAILConfig(demo_batch_size=0)
    assert FinetuneConfig(steps=1).steps == 1
