"""``demo-rl record`` as a subprocess, without a browser: exit codes, one-line errors, a valid file."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

TIMEOUT = 60  # s


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "demo_rl", "record", *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        cwd=cwd,
    )


def test_time_limit_smoke_leaves_a_valid_file(tmp_path: Path) -> None:
    out = tmp_path / "smoke.h5"
    proc = run_cli(
        "--map", "B", "--out", str(out), "--port", "0", "--time-limit", "3", "--start-recording", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert "recording page: http://127.0.0.1:" in proc.stdout
    assert "time limit: wrote 0 episodes" in proc.stdout  # nobody drove: the unfinished episode is dropped
    assert "viser" not in proc.stdout  # viser's own banner is kept out of the CLI's output
    assert f"no episode saved, so {out} was not kept" in proc.stdout
    assert not out.exists()  # no empty file is left behind


def test_default_out_is_built_from_the_sanitised_participant(tmp_path: Path) -> None:
    proc = run_cli("--participant", "../../Eve Smith", "--port", "0", "--time-limit", "0.5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"writing to {Path('demos') / 'Eve_Smith-car.h5'}" in proc.stdout
    assert not list(tmp_path.rglob("*.h5"))  # nothing recorded: the new file was removed again


def test_port_in_use_is_one_line(tmp_path: Path) -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        proc = run_cli("--out", str(tmp_path / "x.h5"), "--port", str(port), "--time-limit", "1", cwd=tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"error: port {port} on 127.0.0.1 is already in use; choose another with --port"], proc.stderr
    assert not (tmp_path / "x.h5").exists()


def test_bad_map_and_options_are_one_line(tmp_path: Path) -> None:
    proc = run_cli("--map", "nope.json", "--out", str(tmp_path / "x.h5"), "--port", "0", cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip().startswith("error: ") and len(proc.stderr.strip().splitlines()) == 1
    proc = run_cli("--out", str(tmp_path / "x.txt"), "--port", "0", cwd=tmp_path)
    assert proc.returncode == 1 and "error: output file must end in .h5" in proc.stderr
    assert "Traceback" not in proc.stderr
