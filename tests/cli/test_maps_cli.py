import json
import subprocess
import sys
from pathlib import Path

from demo_rl.cli.app import main


def test_maps_list(capsys) -> None:
    assert main(["maps", "list"]) == 0
    out = capsys.readouterr().out
    assert all(f"{k}  " in out for k in "ABCDE") and "[test]" in out


def test_maps_check_ok_and_errors(map_file: Path, tmp_path: Path, capsys) -> None:
    assert main(["maps", "check", str(map_file)]) == 0
    assert capsys.readouterr().out.startswith("OK: tiny")
    bad = json.loads(map_file.read_text())
    bad["obstacles"][0] = [[0, 0], [1, 1]]
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(bad))
    assert main(["maps", "check", str(p)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"error: {p}: obstacles[0]: a polygon needs at least 3 distinct vertices, got 2"


def test_maps_check_unreachable_for_one_vehicle(map_file: Path, tmp_path: Path, capsys) -> None:
    d = json.loads(map_file.read_text())
    d["obstacles"] = [
        [[18, 0], [22, 0], [22, 13.6], [18, 13.6]],
        [[18, 16.4], [22, 16.4], [22, 30], [18, 30]],
    ]
    p = tmp_path / "gap.json"
    p.write_text(json.dumps(d))
    assert main(["maps", "check", str(p), "--vehicle", "drone"]) == 0
    assert main(["maps", "check", str(p)]) == 1
    assert "no path from start to goal for the car" in capsys.readouterr().err


def test_maps_show_writes_png(tmp_path: Path) -> None:
    out = tmp_path / "a.png"
    assert main(["maps", "show", "A", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_cli_subprocess_has_no_traceback(tmp_path: Path) -> None:
    p = tmp_path / "broken.json"
    p.write_text("{not json")
    r = subprocess.run([sys.executable, "-m", "demo_rl", "maps", "check", str(p)], capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.startswith("error: ") and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_help_does_not_import_torch() -> None:
    code = "import sys; from demo_rl.cli.app import main; main(['--help']); print('torch' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip().endswith("False"), r.stdout + r.stderr
