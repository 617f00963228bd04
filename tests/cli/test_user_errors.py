"""One error style for every user error (one ``error:`` line on stderr, exit 1), flags without ``<bool>``, and
the output conventions of ``--plot`` / ``--video`` / ``maps show``: the real commands, in subprocesses where the
process's own output matters, on tiny budgets."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from demo_rl.cli.app import main

REPO = Path(__file__).resolve().parents[2]


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env_path = {"PYTHONPATH": str(REPO)}
    import os

    return subprocess.run(
        [sys.executable, "-m", "demo_rl", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env={**os.environ, **env_path, "COLUMNS": "80"},
    )


def one_error_line(proc: subprocess.CompletedProcess[str], *needles: str) -> str:
    assert proc.returncode == 1, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert not re.search(r"[│╭╮╰╯]|Traceback|Usage:", proc.stderr), proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["demos", "generate", "--out", "x.h5", "--episodes", "0"], ("'--episodes'", "greater than or equal to 1")),
        (["record", "--port", "99999"], ("'--port'", "65535")),
        (["evaluate", "--no-such-option"], ("no such option: --no-such-option",)),
        (["evaluate", "--vehicle", "boat"], ("'boat' is not one of 'car', 'drone'",)),
        (["record", "--seed", "-1"], ("seed must be ≥ 0, got -1",)),
        (["watch", "--agent", "heuristic", "--seed", "-1"], ("seed must be ≥ 0, got -1",)),
        (["watch", "--agent", "heuristic", "--difficulty", "1.5"], ("difficulty must be in [0, 1]",)),
        (["maps", "show", "nope-not-a-map"], ()),
        (["evaluate", "--json"], ("'--json' requires an argument",)),
    ],
)
def test_user_errors_are_one_line_and_exit_1(tmp_path: Path, args: list[str], needles: tuple[str, ...]) -> None:
    one_error_line(run_cli(*args, cwd=tmp_path), *needles)
    assert not (tmp_path / "x.h5").exists()


def test_help_still_works_and_a_bare_group_shows_its_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "--help"]) == 0
    assert "--maps" in capsys.readouterr().out
    assert main(["maps"]) == 2  # no command: the group's help, as typer does
    assert "list" in capsys.readouterr().out


def _rows(text: str, option: str) -> list[str]:
    return [line for line in text.splitlines() if re.search(rf"{re.escape(option)}\b", line)]


@pytest.mark.parametrize(
    ("path", "flags"),
    [
        (("evaluate",), ("--quiet", "--no-reference", "--trust-model", "--help")),
        (("demos", "info"), ("--json",)),
        (("finetune",), ("--resume",)),
        (("demos", "generate"), ("--append", "--in-place")),
    ],
)
def test_flags_show_no_bool_placeholder(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], path: tuple[str, ...], flags: tuple[str, ...]
) -> None:
    monkeypatch.setenv("COLUMNS", "120")
    assert main([*path, "--help"]) == 0
    text = capsys.readouterr().out
    assert "<bool>" not in text
    for flag in flags:
        assert _rows(text, flag), (flag, text)
    assert "<int>" in text or "<path>" in text or "FILE" in text  # value options keep their type


def test_vehicle_seed_difficulty_are_declared_once() -> None:
    """Every command's --vehicle, --seed and --difficulty come from cli/options (one help text each kind; the
    vehicle choices from the vehicle registry)."""
    import typer

    from demo_rl.cli.app import app
    from demo_rl.vehicles import VEHICLES

    helps: dict[str, set[str]] = {"--vehicle": set(), "--seed": set(), "--difficulty": set()}
    choices: set[tuple[str, ...]] = set()

    def walk(command: Any) -> None:
        for param in getattr(command, "params", []):
            for name in helps:
                if name in getattr(param, "opts", ()):
                    helps[name].add(param.help or "")
                    if name == "--vehicle":
                        choices.add(tuple(str(c) for c in param.type_descriptor.choices or ()))
        for sub in getattr(command, "commands", {}).values():
            walk(sub)

    walk(typer.main.get_command(app))
    assert choices <= {tuple(VEHICLES), (*VEHICLES, "all")} and tuple(VEHICLES) in choices
    assert len(helps["--vehicle"]) <= 2  # one vehicle, or one vehicle or all
    assert len(helps["--seed"]) <= 3  # with a default; a run's config file's; a page session's
    assert len(helps["--difficulty"]) <= 3  # the shared text; finetune's fixed lesson; none other


def test_plot_and_video_take_folders_checked_before_the_run(tmp_path: Path) -> None:
    one_error_line(run_cli("evaluate", "--maps", "C", "--plot", "plot.png", cwd=tmp_path), "--plot takes a folder")
    one_error_line(run_cli("evaluate", "--maps", "C", "--video", "v.mp4", cwd=tmp_path), "--video takes a folder")
    (tmp_path / "taken").write_text("a file")
    one_error_line(run_cli("evaluate", "--maps", "C", "--plot", "taken", cwd=tmp_path), "a file of that name exists")
    assert not (tmp_path / "plot.png").exists() and not (tmp_path / "v.mp4").exists()
    proc = run_cli("evaluate", "--maps", "C", "--plot", "plots", "--no-reference", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "wrote 1 plot to plots/" in proc.stdout
    assert [p.name for p in (tmp_path / "plots").iterdir()] == ["C_heuristic.png"]


def test_maps_show_says_where_it_wrote_and_takes_a_png_file(tmp_path: Path) -> None:
    proc = run_cli("maps", "show", "C", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"to {(tmp_path / 'map.png').resolve()}" in proc.stdout and (tmp_path / "map.png").exists()
    assert "replacing" in run_cli("maps", "show", "C", cwd=tmp_path).stdout
    (tmp_path / "pics").mkdir()
    one_error_line(run_cli("maps", "show", "C", "--out", "pics", cwd=tmp_path), "takes a PNG file name")
    one_error_line(run_cli("maps", "reference", "C", "--plot", "pics", cwd=tmp_path), "takes a PNG file name")
    one_error_line(run_cli("maps", "show", "C", "--out", "c.jpg", cwd=tmp_path), "ending in .png")


def test_maps_list_columns_line_up(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["maps", "list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 5
    for column in (r"\d+ obstacles", r"\[", r"\] +\S"):
        starts = {re.search(column, line).start() for line in lines}  # type: ignore[union-attr]
        ends = {re.search(column, line).end() for line in lines}  # type: ignore[union-attr]
        assert len(starts) == 1 or len(ends) == 1, (column, lines)


def test_the_bound_line_names_the_part_it_comes_from() -> None:
    from demo_rl.cli.maps import bound_line
    from demo_rl.planning.lower_bound import STEP_ALLOWANCE, BoundBreakdown

    b = BoundBreakdown(
        path_s=14.44, turnaround_s=16.7087, turnaround_contact_free_s=19.1, bound_s=0.0, straight_s=14.56
    )
    b = BoundBreakdown(**{**b.__dict__, "bound_s": max(b.path_s, b.turnaround_s) - STEP_ALLOWANCE})
    line = bound_line(b)
    assert line.startswith("lower bound 16.69 s: the turnaround bound less 17 ms")
    assert "turnaround 16.71 s" in line and "path 14.44 s" in line
    b2 = BoundBreakdown(path_s=13.13, turnaround_s=10.8, turnaround_contact_free_s=12.9, bound_s=13.11, straight_s=13.2)
    assert "the path bound less" in bound_line(b2)


def test_generate_accepts_the_last_seed_its_help_allows(tmp_path: Path) -> None:
    out = tmp_path / "last.h5"
    assert main(["demos", "generate", "--out", str(out), "--seed", "9999999", "--episodes", "1", "--difficulty",
                 "0.1", "--no-progress"]) == 0  # fmt: skip
    assert out.exists()
    proc = run_cli("demos", "generate", "--out", "two.h5", "--seed", "9999999", "--episodes", "2", cwd=tmp_path)
    one_error_line(proc, "seed must be in [0, 9,999,998] for 2 episodes")


def test_counts_are_pluralised() -> None:
    from demo_rl.text import plural

    assert [plural(n, "crash") for n in (0, 1, 2)] == ["0 crashes", "1 crash", "2 crashes"]
    assert plural(1, "episode") == "1 episode" and plural(3, "episode") == "3 episodes"
    assert plural(2, "unfinished episode") == "2 unfinished episodes"
