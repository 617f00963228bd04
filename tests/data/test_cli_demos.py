"""`demo-rl demos info|validate|export` through the real entry point: exit codes and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from demo_rl.cli import demos as demos_cli
from demo_rl.cli.app import main
from demo_rl.errors import DemoFileError


def test_validate_ok(demo_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demos", "validate", str(demo_file)]) == 0
    assert capsys.readouterr().out == "OK: 3 episodes, 30 steps\n"


def test_validate_errors_are_one_line(demo_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x00" * 1000)
    assert main(["demos", "validate", str(junk)]) == 1
    captured = capsys.readouterr()
    assert captured.err.startswith(f"error: {junk}: not an HDF5 file") and captured.err.count("\n") == 1
    assert "Traceback" not in captured.err and captured.out == ""

    with open(demo_file, "r+b") as fh:
        fh.truncate(demo_file.stat().st_size - 100)
    assert main(["demos", "validate", str(demo_file)]) == 1
    assert "corrupt or truncated" in capsys.readouterr().err
    assert main(["demos", "validate", str(tmp_path / "missing.h5")]) == 1
    assert capsys.readouterr().err == f"error: {tmp_path / 'missing.h5'}: no such file\n"


def test_info(demo_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demos", "info", str(demo_file)]) == 0
    out = capsys.readouterr().out
    assert "env: demo_rl/CarMaze-v0" in out and "episodes: 3   steps: 30   success: 66.7%" in out
    assert "participants: p0 (2), p1 (1)" in out and "drivers: human (3)" in out and "maps: A (3)" in out
    assert main(["demos", "info", "--json", str(demo_file)]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["episodes"] == 3 and stats["time_max_s"] == pytest.approx(0.5)


def test_export(demo_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ds"
    assert main(["demos", "export", str(demo_file), "--format", "minari", "--out", str(out)]) == 0
    assert "load_dataset('demo_rl/CarMaze/demos-v0')" in capsys.readouterr().out
    assert (out / "demo_rl/CarMaze/demos-v0/data/metadata.json").exists()
    args = ["demos", "export", str(demo_file), "--out", str(out), "--dataset-id", "demo_rl/CarMaze/demos-v0"]
    assert main(args) == 1
    assert "already exists" in capsys.readouterr().err


def _root() -> typer.Typer:
    root = typer.Typer()
    demos_cli.register(root)
    root.command("noop")(lambda: None)  # a second command keeps `demos` a sub-command
    return root


def test_export_rejects_unknown_format(demo_file: Path, tmp_path: Path) -> None:
    args = ["demos", "export", str(demo_file), "--format", "csv", "--out", str(tmp_path)]
    result = CliRunner().invoke(_root(), args)
    assert result.exit_code == 2 and "csv" in result.output


def test_register_adds_the_group_and_errors_propagate(tmp_path: Path) -> None:
    result = CliRunner().invoke(_root(), ["demos", "validate", str(tmp_path / "none.h5")])
    assert isinstance(result.exception, DemoFileError) and "no such file" in str(result.exception)


def test_cli_module_does_not_import_h5py() -> None:
    code = "import sys, demo_rl.cli.demos; print('h5py' in sys.modules, 'imitation' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
