"""Loading a model never unpickles it: a zip that needs pickle is refused (and runs nothing) unless the user passes
``--trust-model``."""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import pytest

from demo_rl.cli.app import main
from demo_rl.errors import ModelError
from demo_rl.policies.loader import load_policy, trusted_pickles
from demo_rl.policies.testing import tiny_model


class _Payload:
    """Unpickling this runs ``code``: what a hostile model file can carry in SB3's ``data`` entry."""

    def __init__(self, code: str) -> None:
        self.code = code

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (exec, (self.code,))


def _without_card(src: Path, out: Path, marker: Path | None = None) -> Path:
    """``src`` as an SB3 zip of the kind older demo-rl wrote (no card); with ``marker``, its pickled policy class
    writes that file when unpickled (and then fails, as the evil zip of the issue did)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            if info.filename == "card.json":
                continue
            blob = zin.read(info.filename)
            if info.filename == "data" and marker is not None:
                data = json.loads(blob)
                code = f"open({str(marker)!r}, 'w').write('ran')"
                data["policy_class"][":serialized:"] = base64.b64encode(pickle.dumps(_Payload(code))).decode()
                blob = json.dumps(data).encode()
            zout.writestr(info, blob)
    return out


@pytest.fixture(scope="module")
def carded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tiny_model(tmp_path_factory.mktemp("m") / "car.zip", "car")


def test_a_zip_whose_pickle_would_run_code_is_refused_and_runs_nothing(
    carded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "marker.txt"
    evil = _without_card(carded, tmp_path / "evil.zip", marker)
    with pytest.raises(ModelError, match=r"no card\.json model card .* pass --trust-model"):
        load_policy(evil)
    for command in (
        ["evaluate", "--agent", str(evil), "--vehicle", "car", "--maps", "D", "--quiet"],
        ["finetune", "--vehicle", "car", "--init", str(evil), "--out", str(tmp_path / "ft"), "--steps", "64"],
        ["pretrain", "--method", "dagger", "--vehicle", "car", "--expert", str(evil), "--out", str(tmp_path / "pt")],
        ["ensemble", str(evil), str(carded), "--out", str(tmp_path / "ens.zip")],
    ):
        assert main(command) == 1, command
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1 and "--trust-model" in err, (command, err)
    assert not marker.exists()  # nothing from the file ran
    assert not any((tmp_path / n).exists() for n in ("ft", "pt", "ens.zip"))
    # --trust-model is what it says: the file's code runs (and this one then fails to load, in one line)
    assert main(["evaluate", "--agent", str(evil), "--vehicle", "car", "--maps", "D", "--trust-model"]) == 1
    assert marker.exists() and "cannot load the model with PPO.load" in capsys.readouterr().err


def test_trust_model_loads_a_zip_of_an_older_demo_rl_with_a_derived_card(
    carded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import numpy as np

    old = _without_card(carded, tmp_path / "old.zip")
    with pytest.raises(ModelError, match=r"no card\.json"):
        load_policy(old)
    with trusted_pickles():
        loaded = load_policy(old)
    assert loaded.card.vehicle == "car" and loaded.card.policy.net_arch == (8,)
    obs = np.zeros((3, 22), dtype=np.float32)
    assert np.array_equal(loaded.predict(obs)[0], load_policy(carded).predict(obs)[0])  # the same network
    with pytest.raises(ModelError):  # the trust lasts for the block only
        load_policy(old)
    assert main(["evaluate", "--agent", str(old), "--vehicle", "car", "--maps", "D", "--quiet", "--trust-model"]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--agent", str(old), "--vehicle", "car", "--maps", "D", "--quiet"]) == 1  # not sticky
