"""Perturbed driving in demo files (schema 3, DART): the process, applied actions and flags, checks, counts."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from demo_rl.cli.app import main
from demo_rl.data import DemoWriter, load_demos, validate
from demo_rl.data import schema as schema_module
from demo_rl.data.perturb import PerturbConfig, Perturber, count_perturbed, perturb_rng
from demo_rl.data.schema import DemoMetadata
from demo_rl.data.testing import synthetic_metadata, write_synthetic_demos
from demo_rl.errors import ConfigError, DemoFileError

LOW, HIGH = np.full(2, -1.0, np.float32), np.full(2, 1.0, np.float32)
STRONG = PerturbConfig(level=1.0, rate_hz=4.0)


def perturbed_meta(settings: PerturbConfig = STRONG) -> DemoMetadata:
    return dataclasses.replace(synthetic_metadata(), perturbation=settings.to_json_dict(), schema_version=0)


def schedule(seed: int, labels: np.ndarray, settings: PerturbConfig = STRONG) -> tuple[np.ndarray, np.ndarray]:
    p = Perturber(settings, LOW, HIGH, 0.05, perturb_rng(seed))
    out = [p.apply(a) for a in labels]
    return np.stack([a for a, _ in out]), np.array([f for _, f in out])


def write_perturbed(path: Path, steps: int = 60, seed: int = 5) -> dict[str, np.ndarray]:
    """One perturbed episode of random keyboard labels; the applied actions come from the real process."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(steps + 1, 22)).astype(np.float32)
    labels = rng.choice([-1.0, 0.0, 1.0], size=(steps, 2)).astype(np.float32)
    applied, flags = schedule(seed, labels)
    with DemoWriter(path, perturbed_meta()) as w:
        w.begin_episode(obs[0], map_spec="A", driver="human", seed=seed)
        for t in range(steps):
            w.add_step(labels[t], obs[t + 1], 0.0, t == steps - 1, False, keys=[0] * 4, applied_action=applied[t])
        w.end_episode(success=True)
    return {"labels": labels, "applied": applied, "flags": flags}


def test_the_process_is_seeded_and_independent_of_the_labels() -> None:
    zeros, ones = np.zeros((400, 2), np.float32), np.ones((400, 2), np.float32) * 0.5
    a, fa = schedule(3, zeros)
    b, fb = schedule(3, zeros)
    np.testing.assert_array_equal(a, b)
    assert fa.tolist() == fb.tolist() and 0 < fa.sum() < 400
    c, _ = schedule(4, zeros)
    assert not np.array_equal(a, c)  # another episode seed, other perturbations
    d, _ = schedule(3, ones)
    np.testing.assert_array_equal(d - ones != 0, np.clip(a + 0.5, -1, 1) - ones != 0)  # same offsets, other labels
    assert np.all(np.abs(a) <= 1.0)  # clipped to the action space
    runs = np.count_nonzero(np.diff(np.concatenate([[0], fa.astype(int)])) == 1)
    assert runs >= 3 and fa.sum() / runs >= 3  # perturbations are held for several steps (>= 0.2 s at 20 Hz)


def test_level_scales_size_and_zero_never_perturbs() -> None:
    labels = np.zeros((2000, 2), np.float32)
    strong, _ = schedule(1, labels, PerturbConfig(level=1.0, rate_hz=4.0))
    weak, _ = schedule(1, labels, PerturbConfig(level=0.25, rate_hz=4.0))
    assert np.abs(strong).max() >= 0.5 and np.abs(weak).max() <= 0.25 + 1e-6 and np.abs(weak).max() > 0
    none, flags = schedule(1, labels, PerturbConfig(level=0.0))
    assert not flags.any() and not none.any() and not PerturbConfig(level=0.0).active
    with pytest.raises(ConfigError, match=r"perturb level must be in \[0, 1\]"):
        PerturbConfig(level=1.5)


def test_round_trip_is_schema_3_with_labels_and_applied_actions(tmp_path: Path) -> None:
    path = tmp_path / "p.h5"
    arrays = write_perturbed(path)
    with h5py.File(path) as f:
        assert f.attrs["schema_version"] == 3 and json.loads(f.attrs["perturbation"])["level"] == 1.0
        assert f["episode_0/perturbed"].dtype == np.uint8
    demos = validate(path)
    assert demos.metadata.schema_version == 3 and demos.metadata.perturbation == STRONG.to_json_dict()
    ep = demos.episodes[0]
    assert ep.applied_actions is not None and ep.perturbed is not None
    np.testing.assert_array_equal(ep.actions, arrays["labels"])  # the label, what BC trains on
    np.testing.assert_array_equal(ep.applied_actions, arrays["applied"])
    assert ep.perturbed.tolist() == arrays["flags"].astype(int).tolist() and ep.perturbed.any()
    differs = np.any(ep.applied_actions != ep.actions, axis=1)
    assert differs.tolist() == ep.perturbed.astype(bool).tolist()  # they differ exactly at the flagged steps
    np.testing.assert_array_equal(ep.to_trajectory().acts, arrays["labels"])


def test_older_files_read_as_unperturbed_and_older_readers_refuse(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    plain = write_synthetic_demos(tmp_path / "plain.h5")
    with h5py.File(plain) as f:
        assert f.attrs["schema_version"] == 1 and "perturbation" not in f.attrs
    demos = load_demos(plain)
    assert demos.metadata.perturbation is None
    assert all(ep.applied_actions is None and ep.perturbed is None for ep in demos.episodes)
    path = tmp_path / "p.h5"
    write_perturbed(path)
    monkeypatch.setattr(schema_module, "SCHEMA_VERSION", 2)
    with pytest.raises(DemoFileError, match=r"schema version 3 is newer than supported \(2\); upgrade demo-rl"):
        load_demos(path)
    assert load_demos(plain).num_episodes == 3


def test_counts_and_demos_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "p.h5"
    arrays = write_perturbed(path)
    counts = count_perturbed(load_demos(path).episodes, 1.0)
    assert counts.perturbed_steps == int(arrays["flags"].sum()) and counts.steps == 60 and counts.episodes == 1
    assert main(["demos", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"perturbed (level 1): {counts.perturbed_steps} of 60 steps" in out and "(schema 3," in out
    assert main(["demos", "info", "--json", str(path)]) == 0
    assert json.loads(capsys.readouterr().out)["perturbed"]["perturbed_steps"] == counts.perturbed_steps
    plain = write_synthetic_demos(tmp_path / "plain.h5")
    assert main(["demos", "info", str(plain)]) == 0
    assert "perturbed" not in capsys.readouterr().out


def test_per_step_checks(tmp_path: Path) -> None:
    obs = np.zeros(22, np.float32)
    with DemoWriter(tmp_path / "a.h5", perturbed_meta()) as w:
        w.begin_episode(obs, map_spec="A", driver="human")
        with pytest.raises(DemoFileError, match="needs the applied action on every step"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4)
        with pytest.raises(DemoFileError, match="applied action has shape"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, applied_action=[0.0])
        with pytest.raises(DemoFileError, match="NaN or inf"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, applied_action=[np.nan, 0])
        with pytest.raises(DemoFileError, match="outside the action space"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, applied_action=[2.0, 0])
        assert w.episode_steps == 0
        w.discard_episode()
    with DemoWriter(tmp_path / "p.h5", synthetic_metadata()) as w:
        w.begin_episode(obs, map_spec="A", driver="human")
        with pytest.raises(DemoFileError, match="the file is not perturbed"):
            w.add_step([0, 0], obs, 0.0, False, False, keys=[0] * 4, applied_action=[0, 0])
        w.discard_episode()


def test_appending_needs_the_same_settings(tmp_path: Path) -> None:
    plain = write_synthetic_demos(tmp_path / "plain.h5")
    with pytest.raises(DemoFileError, match="cannot append, one holds perturbed driving"):
        DemoWriter(plain, perturbed_meta())
    path = tmp_path / "p.h5"
    write_perturbed(path)
    with pytest.raises(DemoFileError, match="cannot append, its perturbation settings differ"):
        DemoWriter(path, perturbed_meta(PerturbConfig(level=0.5)))
    with pytest.raises(DemoFileError, match="needs schema version 3"):
        dataclasses.replace(synthetic_metadata(), perturbation=STRONG.to_json_dict(), schema_version=2)
    with pytest.raises(DemoFileError, match="unknown"):
        dataclasses.replace(synthetic_metadata(), perturbation={"level": 1.0, "wobble": 2}, schema_version=0)


def test_validate_checks_the_datasets(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = {
        "missing": (lambda f: f.__delitem__("episode_0/perturbed"), "a perturbed episode needs both"),
        "flag": (lambda f: _flip(f, "episode_0/perturbed"), "perturbed disagrees with applied_actions"),
        "shape": (lambda f: _reshape(f, "episode_0/applied_actions"), "applied_actions have shape"),
        "range": (lambda f: _set(f, "episode_0/applied_actions", 3.0), "applied_actions lie outside"),
    }
    for name, (damage, message) in cases.items():
        path = tmp_path / f"{name}.h5"
        write_perturbed(path)
        with h5py.File(path, "a") as f:
            damage(f)
        assert main(["demos", "validate", str(path)]) == 1
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, (name, err)


def _flip(f: h5py.File, name: str) -> None:
    data = f[name][()]
    data[0] = 1 - data[0]
    del f[name]
    f[name] = data


def _reshape(f: h5py.File, name: str) -> None:
    data = f[name][()]
    del f[name]
    f[name] = data[:-1]


def _set(f: h5py.File, name: str, value: float) -> None:
    data = f[name][()]
    data[0, 0] = value
    del f[name]
    f[name] = data
