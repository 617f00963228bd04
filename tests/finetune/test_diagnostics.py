"""The diagnostics every fine-tuning run records (issue 23): eval.csv's deterministic and sampled columns, the
per-rollout diag/ columns, diagnostics.json, and that none of it disturbs a resumed run."""

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch as th

from demo_rl.envs.config import TRAINING_ENV
from demo_rl.finetune.config import FinetuneConfig, PPOConfig, ResidualConfig, WarmupConfig
from demo_rl.finetune.curriculum import Curriculum
from demo_rl.finetune.diagnostics import DIAG_FIELDS, EVAL_FIELDS
from demo_rl.finetune.train import finetune
from demo_rl.policies.loader import load_policy

TINY = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(32, 32))
QUIET = {"progress_bar": False, "echo": lambda s: None}
SUMMARY_KEYS = {
    "steps",
    "rollouts",
    "warmup_rollouts",
    "explained_variance",
    "action_std",
    "kl_to_start",
    "evaluations",
    "first_evaluation",
    "last_evaluation",
}


def _cfg(**kw: object) -> FinetuneConfig:
    base: dict[str, object] = {"steps": 384, "seed": 3, "ppo": TINY, "checkpoint_every": 128}
    base.update(kw)
    return FinetuneConfig(**base)  # type: ignore[arg-type]


def _residual_eval_cfg(**kw: object) -> FinetuneConfig:
    """A residual of the heuristic car: its deterministic policy (about the driver) reaches the goal of an easy
    map, its sampled one (std 1 × scale 0.5 of noise) drives differently."""
    ev: dict[str, object] = {
        "residual": ResidualConfig(base="heuristic"),
        "eval_every": 256,
        "eval_episodes": 2,
        "eval_difficulty": 0.0,
        "eval_time_limit_s": 10.0,
    }
    ev.update(kw)
    return _cfg(steps=256, **ev)


def _eval_rows(run: Path) -> list[dict[str, str]]:
    with open(run / "eval.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_eval_csv_has_the_deterministic_and_sampled_policy_and_a_seed_reproduces_it(tmp_path: Path) -> None:
    finetune(_residual_eval_cfg(), Curriculum.single(0.0), tmp_path / "a", **QUIET)  # type: ignore[arg-type]
    header = (tmp_path / "a" / "eval.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == EVAL_FIELDS
    rows = _eval_rows(tmp_path / "a")
    assert [int(r["steps"]) for r in rows] == [0, 256]
    for r in rows:
        for key in ("success_rate", "mean_time_s", "sampled_success_rate", "sampled_mean_time_s"):
            assert math.isfinite(float(r[key])), (key, r)
        assert float(r["success_gap"]) == pytest.approx(float(r["success_rate"]) - float(r["sampled_success_rate"]))
        assert float(r["time_gap_s"]) == pytest.approx(float(r["sampled_mean_time_s"]) - float(r["mean_time_s"]))
    first = rows[0]
    assert float(first["success_rate"]) == 1.0 and 0 < float(first["finished_time_s"]) < 10.0  # the driver
    assert first["sampled_mean_time_s"] != first["mean_time_s"]  # the sampled policy drives another way
    finetune(_residual_eval_cfg(), Curriculum.single(0.0), tmp_path / "b", **QUIET)  # type: ignore[arg-type]
    assert (tmp_path / "a" / "eval.csv").read_text() == (tmp_path / "b" / "eval.csv").read_text()
    summary = json.loads((tmp_path / "a" / "diagnostics.json").read_text())
    assert summary["first_evaluation"]["steps"] == 0 and summary["last_evaluation"]["steps"] == 256
    assert summary["first_evaluation"]["sampled_mean_time_s"] == pytest.approx(float(first["sampled_mean_time_s"]))


def _scratch_policy(tmp_path: Path, ppo: PPOConfig) -> Path:
    finetune(_cfg(steps=128, ppo=ppo), Curriculum.single(0.0), tmp_path / "init", **QUIET)  # type: ignore[arg-type]
    return tmp_path / "init" / "model.zip"


@pytest.mark.parametrize("head", ["gaussian", "mixture"])
def test_progress_has_the_diag_columns_and_the_kl_to_the_start_grows_from_zero(tmp_path: Path, head: str) -> None:
    ppo = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(32, 32), action_head=head)  # type: ignore[arg-type]
    init = _scratch_policy(tmp_path, ppo)
    lines: list[str] = []
    out = tmp_path / "ft"
    finetune(
        _cfg(ppo=ppo, warmup=WarmupConfig(rollouts=1), init_std=0.3),
        Curriculum.single(0.0),
        out,
        init=init,
        progress_bar=False,
        echo=lines.append,
    )
    header = (out / "progress.csv").read_text().splitlines()[0].split(",")
    assert set(DIAG_FIELDS) <= set(header) and header[-2:] == ["fps", "wall_s"]
    rows = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    assert len(rows) == 3
    kl = [r["diag/kl_to_start"] for r in rows]
    # Rollout 1 is collected by the start policy, rollout 2 after the warm-up update (actor frozen), rollout 3
    # after an actor update.
    # (The mixture head's KL is a one-sample estimate, which can fall below 0 when the policies are close.)
    assert abs(kl[0]) < 1e-6 and abs(kl[1]) < 1e-6 and (kl[2] if head == "gaussian" else abs(kl[2])) > 1e-6, kl
    assert [r["diag/critic_warmup"] for r in rows] == [1.0, 0.0, 0.0]
    assert all(math.isfinite(r["diag/explained_variance"]) for r in rows)
    if head == "gaussian":
        assert rows[0]["diag/action_std"] == pytest.approx(0.3, rel=1e-5)  # init_std, exactly
    else:  # the components' std and the chance of drawing a component other than the deterministic one's
        assert rows[0]["diag/action_std"] > 0.3
    summary = json.loads((out / "diagnostics.json").read_text())
    assert set(summary) == SUMMARY_KEYS
    assert summary["explained_variance"]["after_warmup"] == pytest.approx(rows[1]["diag/explained_variance"])
    assert summary["explained_variance"]["end"] == pytest.approx(rows[-1]["diag/explained_variance"])
    assert summary["kl_to_start"] == {"start": pytest.approx(kl[0], abs=1e-9), "end": pytest.approx(kl[-1])}
    assert summary["warmup_rollouts"] == 1 and summary["rollouts"] == 3 and summary["evaluations"] == []
    assert any(line.startswith("critic warm-up done after 1 rollouts: explained variance") for line in lines)
    assert any(line.startswith("diagnostics: critic explained variance") for line in lines)


def test_from_scratch_there_is_no_start_policy(tmp_path: Path) -> None:
    out = tmp_path / "run"
    finetune(_cfg(steps=256), Curriculum.single(0.0), out, **QUIET)  # type: ignore[arg-type]
    row = json.loads((out / "progress.jsonl").read_text().splitlines()[0])
    assert math.isnan(row["diag/kl_to_start"]) and row["diag/action_std"] == pytest.approx(1.0, rel=1e-4)
    summary = json.loads((out / "diagnostics.json").read_text())
    assert summary["kl_to_start"] == {"start": None, "end": None} and summary["first_evaluation"] is None


def test_the_mixture_spread_is_the_rms_distance_of_a_sample_from_the_mode() -> None:
    from demo_rl.policies.mixture import GaussianMixtureDistribution

    dist = GaussianMixtureDistribution(action_dim=2, n_components=3)
    gen = th.Generator().manual_seed(0)
    params = th.randn(4, 3 * 3, generator=gen)
    dist.proba_distribution(params, th.log(th.tensor([[0.2, 0.4], [0.1, 0.3], [0.5, 0.2]])))
    th.manual_seed(0)
    samples = dist._mixture().sample((40_000,))  # (S, 4, 2)
    mc = ((samples - dist.mode()) ** 2).mean(0).sqrt()
    np.testing.assert_allclose(dist.spread_around_mode().numpy(), mc.numpy(), rtol=0.03)


def _short(**kw: object) -> FinetuneConfig:
    ppo = PPOConfig(n_envs=2, n_steps=32, batch_size=32, n_epochs=2, net_arch=(16, 16))
    base: dict[str, object] = {
        "steps": 320,
        "seed": 4,
        "ppo": ppo,
        "checkpoint_every": 64,
        "env": replace(TRAINING_ENV, stall_timeout_s=1.0),
        "warmup": WarmupConfig(rollouts=2),
        "eval_every": 128,
        "eval_episodes": 1,
        "eval_time_limit_s": 3.0,
        "eval_difficulty": 0.0,
    }
    base.update(kw)
    return FinetuneConfig(**base)  # type: ignore[arg-type]


def test_a_resumed_run_from_init_has_the_uninterrupted_runs_weights_and_diagnostics(tmp_path: Path) -> None:
    """The start policy is rebuilt on resume and the sampled evaluations and the mixture-free KL leave every RNG
    as it was: a run from --init stopped mid-way ends as an uninterrupted one, logs and diagnostics included."""
    finetune(_short(steps=64, warmup=WarmupConfig()), Curriculum.single(0.0), tmp_path / "init", **QUIET)  # type: ignore[arg-type]
    init = tmp_path / "init" / "model.zip"
    cur = Curriculum.single(0.0)
    finetune(_short(), cur, tmp_path / "whole", init=init, **QUIET)  # type: ignore[arg-type]
    finetune(_short(steps=192), cur, tmp_path / "split", init=init, **QUIET)  # type: ignore[arg-type]
    finetune(_short(), cur, tmp_path / "split", resume=True, steps=320, **QUIET)  # type: ignore[arg-type]
    a, b = (load_policy(tmp_path / d / "model.zip").policy.state_dict() for d in ("whole", "split"))
    assert all(th.equal(a[k], b[k]) for k in a)
    rows = [(tmp_path / d / "progress.csv").read_text().splitlines() for d in ("whole", "split")]
    strip = [[",".join(r.split(",")[:-2]) for r in rs] for rs in rows]  # without fps and wall_s
    assert strip[0] == strip[1] and len(strip[0]) == 1 + 5
    assert (tmp_path / "whole" / "eval.csv").read_text() == (tmp_path / "split" / "eval.csv").read_text()
    whole, split = ((tmp_path / d / "diagnostics.json").read_text() for d in ("whole", "split"))
    assert whole == split
    kl = [json.loads(r)["diag/kl_to_start"] for r in (tmp_path / "split" / "progress.jsonl").read_text().splitlines()]
    assert kl[:3] == [0.0, 0.0, 0.0] and kl[-1] > 0  # two warm-up updates leave the actor as it started
