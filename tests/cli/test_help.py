"""Every ``demo-rl ... --help`` at 80 columns: choices shown, no cut-off text, no RST markup, true defaults."""

from __future__ import annotations

import re
from typing import Any

import pytest
import typer

from demo_rl.cli.app import app, main

CHOICE_OPTIONS: dict[str, tuple[str, ...]] = {
    "--vehicle": ("car", "drone"),
    "--method": ("bc", "gail", "bc+gail", "dagger", "hg-dagger"),
    "--backend": ("local", "ray"),
    "--format": ("minari",),
    "--driver": ("heuristic",),
}
"""Options with a fixed set of values, and values their help rows must show. (``ensemble --rule`` is left out:
its choices are being reworked elsewhere.)"""


def _command_paths(command: Any, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    paths = [prefix]
    for name, sub in sorted(getattr(command, "commands", {}).items()):
        paths += _command_paths(sub, (*prefix, name))
    return paths


COMMANDS = _command_paths(typer.main.get_command(app))


def test_every_command_is_checked() -> None:
    for expected in (
        ("record",),
        ("watch",),
        ("pretrain",),
        ("finetune",),
        ("evaluate",),
        ("ensemble",),
        ("demos", "export"),
    ):
        assert expected in COMMANDS


@pytest.fixture
def help_text(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Any:
    monkeypatch.setenv("COLUMNS", "80")
    monkeypatch.delenv("TERMINAL_WIDTH", raising=False)

    def run(path: tuple[str, ...]) -> str:
        assert main([*path, "--help"]) == 0
        captured = capsys.readouterr()
        assert not captured.err
        return captured.out

    return run


def _option_rows(text: str, option: str) -> list[str]:
    """The first line of every row of ``option`` in the options panel."""
    return [line for line in text.splitlines() if re.match(rf"^│\s*\*?\s*{re.escape(option)}\s", line)]


@pytest.mark.parametrize("path", COMMANDS, ids=lambda p: " ".join(p) or "demo-rl")
def test_help_reads_well_at_80_columns(path: tuple[str, ...], help_text: Any) -> None:
    text = help_text(path)
    assert "Usage:" in text
    assert all(len(line) <= 80 for line in text.splitlines()), max(text.splitlines(), key=len)
    assert "``" not in text  # RST markup of docstrings
    assert "…" not in text  # rich cut a word that did not fit its column
    assert "[[" not in text and "...}..." not in text  # doubled optional / repeat markers
    for option, values in CHOICE_OPTIONS.items():
        for row in _option_rows(text, option):
            assert "<str>" not in row, row
            shown = row if option != "--method" else " ".join(_row_block(text, row))
            assert all(v in shown for v in values), (option, row)


def _row_block(text: str, first: str) -> list[str]:
    lines = text.splitlines()
    i = lines.index(first)
    return [first, *[line for line in lines[i + 1 : i + 3] if re.match(r"^│\s{20,}", line)]]


def test_choice_options_are_choices(help_text: Any, capsys: pytest.CaptureFixture[str]) -> None:
    for path in (("pretrain",), ("finetune",), ("evaluate",)):
        text = help_text(path)
        assert "<car|drone>" in _option_rows(text, "--vehicle")[0]
    assert "<local|ray>" in _option_rows(help_text(("ablate",)), "--backend")[0]
    assert "<car|drone|all>" in _option_rows(help_text(("maps", "check")), "--vehicle")[0]
    # typer itself refuses a value that is not a choice (one error line, exit 1), before anything runs.
    assert main(["pretrain", "--out", "x", "--method", "dqn"]) == 1
    err = " ".join(re.sub(r"[│╭╮╰╯─]", " ", capsys.readouterr().err).split())
    assert "'dqn' is not one of 'bc', 'gail', 'bc+gail', 'dagger'" in err


def test_help_names_files_that_exist_and_true_defaults(help_text: Any) -> None:
    from demo_rl.config import project_file
    from demo_rl.finetune.config import FinetuneConfig, PPOConfig
    from demo_rl.pretrain.config import GAILConfig

    pretrain = help_text(("pretrain",))
    finetune = help_text(("finetune",))
    for text in (pretrain, finetune):
        for path in re.findall(r"[\w./-]+/[\w./-]+\.(?:yaml|py)", text.replace("\n", " ")):
            assert project_file(path.rstrip(".")).exists(), path
    flat = " ".join(re.sub(r"[│╭╮╰╯─]", " ", finetune).split())
    assert f"default {FinetuneConfig().steps:,}" in flat and f"default {PPOConfig().n_envs}," in flat
    assert f"default {FinetuneConfig().seed}," in flat
    assert "car.yaml or drone.yaml in pipelines/curricula/" in flat
    assert project_file("pipelines/curricula/car.yaml").exists() and project_file("pipelines/curricula/drone.yaml")
    flat = " ".join(re.sub(r"[│╭╮╰╯─]", " ", pretrain).split())
    assert f"default {GAILConfig().total_timesteps:,}" in flat
    assert "pipelines/pretrain/bc.yaml" not in flat


def test_record_help_documents_the_keys(help_text: Any) -> None:
    flat = " ".join(help_text(("record",)).split())
    for phrase in ("R again stops it and keeps the episode in progress", "E ends the episode", "X or Backspace"):
        assert phrase in flat
