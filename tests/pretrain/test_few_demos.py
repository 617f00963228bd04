"""Pretraining from the handful of episodes a person records (issue 23): the batches fit the data, the split keeps a
validation episode, and only demos too short to train on are refused."""

import json
from pathlib import Path

import numpy as np
import pytest

from demo_rl.errors import ConfigError
from demo_rl.finetune.config import PPOConfig
from demo_rl.pretrain.config import BCConfig, GAILConfig, PretrainConfig
from demo_rl.pretrain.dataset import MIN_BATCH_TRANSITIONS, fit_batch
from demo_rl.pretrain.run import pretrain
from demo_rl.pretrain.testing import write_scripted_demos

SMALL = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(32, 32))


@pytest.fixture(scope="module")
def five_episodes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Five successful heuristic car episodes on easy random maps: about 100 steps each, as a person's."""
    from demo_rl.demos.generate import generate_demos

    path = tmp_path_factory.mktemp("demos") / "five.h5"
    generate_demos(path, vehicle="car", episodes=5, difficulty=0.0, seed=0)
    return path


def _n_transitions(path: Path) -> int:
    from demo_rl.data import load_demos

    return sum(ep.num_steps for ep in load_demos(path).episodes)


def test_fit_batch() -> None:
    assert fit_batch(2000, 1024, "GAIL") == 1024
    assert fit_batch(1024, 1024, "GAIL") == 1024
    assert fit_batch(557, 1024, "GAIL") == 512
    assert fit_batch(MIN_BATCH_TRANSITIONS, 256, "BC") == MIN_BATCH_TRANSITIONS
    with pytest.raises(
        ConfigError,
        match=r"^GAIL needs at least 32 demo transitions in the training episodes, they hold 31; record more",
    ):
        fit_batch(31, 1024, "GAIL")


@pytest.mark.parametrize("method", ["bc", "gail", "bc+gail"])
def test_every_method_trains_from_five_episodes_with_the_default_batches(
    five_episodes: Path, tmp_path: Path, method: str
) -> None:
    n = _n_transitions(five_episodes)
    assert 400 < n < 1024  # fewer than GAIL's default demo_batch_size
    cfg = PretrainConfig(
        method=method,  # type: ignore[arg-type]
        ppo=SMALL,
        bc=BCConfig(epochs=3),
        gail=GAILConfig(total_timesteps=128, n_disc_updates_per_round=1),
        eval_maps=(),
    )
    lines: list[str] = []
    out = tmp_path / method
    policy = pretrain(cfg, [five_episodes], out, progress_bar=False, echo=lines.append)
    assert policy.exists()
    meta = json.loads((out / "meta.json").read_text())
    assert len(meta["episodes"]["train"]) == 4 and len(meta["episodes"]["validation"]) == 1
    metrics = json.loads((out / "metrics.json").read_text())
    gail_lines = [line for line in lines if line.startswith("GAIL: ")]
    if "gail" in method:
        g = metrics["gail"]
        assert g["demo_batch_size_configured"] == 1024 and g["demo_transitions"] < 1024
        assert g["demo_batch_size"] == 2 ** int(np.log2(g["demo_transitions"])) == 256
        assert gail_lines == [
            f"GAIL: the training demos hold {g['demo_transitions']} transitions, fewer than gail.demo_batch_size "
            "1024: using 256"
        ]
        assert len(g["rounds"]) == 1 and (out / "reward_net.pt").exists()
    else:
        assert not gail_lines and "gail" not in metrics
    if "bc" in method:
        b = metrics["bc"]
        assert b["batch_size"] == 256 and b["train_transitions"] >= 256 and b["validation_transitions"] > 0
        assert not any(line.startswith("BC: the training episodes hold") for line in lines)


def test_bc_fits_its_batch_and_early_stops_on_one_validation_episode(five_episodes: Path, tmp_path: Path) -> None:
    cfg = PretrainConfig(method="bc", ppo=SMALL, bc=BCConfig(epochs=25, batch_size=1024, patience=2), eval_maps=())
    lines: list[str] = []
    pretrain(cfg, [five_episodes], tmp_path / "bc", progress_bar=False, echo=lines.append)
    b = json.loads((tmp_path / "bc" / "metrics.json").read_text())["bc"]
    n = b["train_transitions"]
    assert (
        b["batch_size"] == 256
        and f"BC: the training episodes hold {n} transitions, fewer than bc.batch_size 1024: using 256" in lines
    )
    val = [row["validation"]["neglogp"] for row in b["history"]]
    assert all(np.isfinite(val)) and len(val) == b["epochs_run"]
    assert b["best_epoch"] == int(np.argmin(val)) + 1  # the best epoch's weights are the ones kept
    if b["epochs_run"] < 25:
        assert b["epochs_run"] - b["best_epoch"] == 2
        assert any(line.startswith("BC: early stop at epoch") for line in lines)


def test_one_episode_trains_without_a_validation_episode_and_says_so(tmp_path: Path) -> None:
    demos = write_scripted_demos(tmp_path / "one.h5", "car", episodes=1, max_steps=100)
    cfg = PretrainConfig(method="bc", ppo=SMALL, bc=BCConfig(epochs=2), eval_maps=())
    lines: list[str] = []
    assert pretrain(cfg, [demos], tmp_path / "bc", progress_bar=False, echo=lines.append).exists()
    assert "BC: only 1 demo episode, none to hold out for validation: early stopping watches the training loss" in lines
    assert "BC: the training episodes hold 100 transitions, fewer than bc.batch_size 256: using 64" in lines


@pytest.mark.parametrize("method", ["bc", "gail"])
def test_demos_too_short_to_train_on_are_refused_before_the_run_folder(tmp_path: Path, method: str) -> None:
    demos = write_scripted_demos(tmp_path / "short.h5", "car", episodes=2, max_steps=20)  # 1 training episode
    cfg = PretrainConfig(method=method, ppo=SMALL, eval_maps=())  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=rf"^{method.upper()} needs at least 32 demo transitions .* they hold 20;"):
        pretrain(cfg, [demos], tmp_path / "out", progress_bar=False, echo=lambda s: None)
    assert not (tmp_path / "out").exists()
