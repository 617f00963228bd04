"""Residual RL over the frozen start policy (demo_rl.policies.frozen_base): the clone's action plus a bounded,
zero-initialised correction; the clone's weights never change."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th

from demo_rl.agents import ModelAgent, load_agent
from demo_rl.agents.evaluator import run_spec
from demo_rl.agents.spec import EvaluationSpec
from demo_rl.cli.app import main
from demo_rl.envs.config import TRAINING_OBSERVATION
from demo_rl.envs.registration import env_class
from demo_rl.errors import ConfigError, ModelError
from demo_rl.finetune.config import FinetuneConfig, PPOConfig, RegulariserConfig, WarmupConfig
from demo_rl.finetune.curriculum import Completion, Curriculum, Lesson
from demo_rl.finetune.train import finetune
from demo_rl.policies.ensemble import build_ensemble
from demo_rl.policies.frozen_base import ResidualOverBasePolicy
from demo_rl.policies.loader import card_parameters, load_policy
from demo_rl.policies.residual import ResidualConfig
from demo_rl.policies.testing import tiny_model

GAUSSIAN = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(16, 16), log_std_init=-1.5)
MIXTURE = PPOConfig(
    n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(16,), action_head="mixture", mixture_components=3
)
OVER = ResidualConfig(base="init", scale=0.3)
SPEC = EvaluationSpec(maps=("A", "C"), random_maps=2, difficulty=0.3, seed=20_000_000, time_limit_s=15.0)
"""Two named and two random maps, up to 300 steps each."""
QUIET: dict[str, Any] = {"progress_bar": False, "echo": lambda s: None}


def _cur() -> Curriculum:
    return Curriculum(lessons=(Lesson("a", 0.3, completion=Completion(threshold=0.5, min_lesson_length=1)),))


def _cfg(ppo: PPOConfig = GAUSSIAN, **kw: Any) -> FinetuneConfig:
    fields: dict[str, Any] = {"steps": 128, "seed": 1, "ppo": ppo, "checkpoint_every": 128, "residual": OVER}
    return FinetuneConfig(**{**fields, **kw})


@pytest.fixture(scope="module")
def clones(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A briefly trained car clone of each head (the fine-tuning observation)."""
    tmp = tmp_path_factory.mktemp("clones")
    return {
        name: tiny_model(tmp / f"{name}.zip", "car", ppo=ppo, observation=TRAINING_OBSERVATION, train_steps=128)
        for name, ppo in (("gaussian", GAUSSIAN), ("mixture", MIXTURE))
    }


def _records(path: Path, vehicle: str = "car") -> list[Any]:
    env = env_class(vehicle)(map="C")
    return [ep.rollout for ep in run_spec(SPEC, vehicle, load_agent(str(path), vehicle, env), trace=lambda t: True)]


@pytest.mark.parametrize("head", ["gaussian", "mixture"])
def test_a_fresh_residual_drives_exactly_like_its_base(head: str, clones: dict[str, Path], tmp_path: Path) -> None:
    """One rollout of finetune (all of it the critic warm-up: the correction has not moved) gives a model whose
    evaluation records are the clone's, episode by episode, though its network has two actors."""
    ppo = GAUSSIAN if head == "gaussian" else MIXTURE
    out = finetune(_cfg(ppo), _cur(), tmp_path / "run", init=clones[head], **QUIET)
    model = load_policy(out)
    assert isinstance(model.policy, ResidualOverBasePolicy)
    assert model.card.residual == OVER and model.card.policy.action_head == "gaussian"
    assert model.card.base_policy is not None and model.card.base_policy.action_head == head
    assert isinstance(load_agent(str(out), "car", env_class("car")(map="C")), ModelAgent)  # no wrapper, no driver
    clone, fresh = _records(clones[head]), _records(out)
    assert len(clone) == 4 and sum(r.steps for r in clone) > 200
    for a, b in zip(clone, fresh, strict=True):
        assert a.steps == b.steps and a.info == b.info
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.drive, b.drive)


def _mean_and_base(policy: Any, obs: np.ndarray) -> tuple[th.Tensor, th.Tensor]:
    x = th.as_tensor(obs)
    with th.no_grad():
        return policy.get_distribution(x).distribution.mean, policy.base_actions(x)


def test_ppo_moves_the_correction_within_its_bound_and_never_the_base(clones: dict[str, Path], tmp_path: Path) -> None:
    clone = load_policy(clones["gaussian"]).policy
    cfg = _cfg(steps=640, warmup=WarmupConfig(rollouts=1), ppo=GAUSSIAN)
    out = finetune(cfg, _cur(), tmp_path / "run", init=clones["gaussian"], **QUIET)
    policy = load_policy(out).policy
    linears = [m for m in clone.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)] + [clone.action_net]
    for (weight, bias), src in zip(policy.base.layers(), linears, strict=True):  # bitwise the clone's
        assert th.equal(weight, src.weight) and th.equal(bias, src.bias)
    assert not any(b.requires_grad for b in policy.base.buffers())  # buffers: no gradient, not in the optimiser
    assert not any("base" in name for name, _ in policy.named_parameters())
    assert float(policy.action_net.linear.weight.abs().max()) > 0  # the correction moved
    rng = np.random.default_rng(0)
    space = policy.observation_space
    obs = rng.uniform(np.maximum(space.low, -3), np.minimum(space.high, 3), (2000, space.shape[0])).astype(np.float32)
    mean, base = _mean_and_base(policy, obs)
    with th.no_grad():
        assert th.equal(base, clone.get_distribution(th.as_tensor(obs)).distribution.mean)
    gap = (mean - base).abs()
    assert 0 < float(gap.max()) <= OVER.scale
    with th.no_grad():  # however large the correction's weights grow, it stays within ±scale
        policy.action_net.linear.weight.mul_(1e6)
    mean, base = _mean_and_base(policy, obs)
    gap = (mean - base).abs()
    assert 0.9 * OVER.scale < float(gap.max()) <= OVER.scale + 1e-6  # (float32's rounding of base + 0.3)


def test_a_resumed_residual_run_ends_with_the_uninterrupted_runs_weights(
    clones: dict[str, Path], tmp_path: Path
) -> None:
    cfg = _cfg(steps=512, warmup=WarmupConfig(rollouts=1))
    finetune(cfg, _cur(), tmp_path / "whole", init=clones["gaussian"], **QUIET)
    finetune(
        _cfg(steps=256, warmup=WarmupConfig(rollouts=1)), _cur(), tmp_path / "split", init=clones["gaussian"], **QUIET
    )
    finetune(cfg, _cur(), tmp_path / "split", resume=True, steps=512, **QUIET)
    for name in ("model.zip", "checkpoints/step_384.zip", "checkpoints/step_512.zip"):
        a = load_policy(tmp_path / "whole" / name).policy.state_dict()
        b = load_policy(tmp_path / "split" / name).policy.state_dict()
        assert a.keys() == b.keys() and all(th.equal(a[k], b[k]) for k in a), name
    card = load_policy(tmp_path / "split" / "checkpoints" / "step_384.zip").card
    assert card.residual == OVER and card.base_policy is not None


def test_refusals_are_one_line(clones: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ConfigError, match=r"residual\.base: init corrects the --init policy, and this run has no"):
        finetune(_cfg(), _cur(), tmp_path / "a", **QUIET)
    heuristic = tiny_model(
        tmp_path / "h.zip", residual=ResidualConfig("heuristic", 0.5), observation=TRAINING_OBSERVATION
    )
    with pytest.raises(
        ModelError, match=r"residual of the heuristic driver .*; residual\.base: init corrects an ordinary"
    ):
        finetune(
            _cfg(ppo=PPOConfig(n_envs=2, n_steps=64, batch_size=64, net_arch=(8,))),
            _cur(),
            tmp_path / "b",
            init=heuristic,
            **QUIET,
        )
    over = finetune(_cfg(), _cur(), tmp_path / "c", init=clones["gaussian"], **QUIET)
    with pytest.raises(ModelError, match=r"residual over its frozen start policy at scale 0\.3; residual\.base: init"):
        finetune(_cfg(), _cur(), tmp_path / "d", init=over, **QUIET)
    with pytest.raises(ModelError, match=r"a residual over its frozen start policy at scale 0\.3, this run trains an"):
        finetune(_cfg(residual=ResidualConfig()), _cur(), tmp_path / "e", init=over, **QUIET)
    members = [
        tiny_model(tmp_path / f"m{k}.zip", ppo=GAUSSIAN, observation=TRAINING_OBSERVATION, seed=k) for k in (1, 2)
    ]
    build_ensemble(members, tmp_path / "ens.zip")
    with pytest.raises(ModelError, match="an ensemble of policies cannot be fine-tuned"):
        finetune(_cfg(), _cur(), tmp_path / "f", init=tmp_path / "ens.zip", **QUIET)
    assert not any((tmp_path / n).exists() for n in "abdef")
    config = tmp_path / "cfg.yaml"
    config.write_text("steps: 128\nresidual: {base: init, scale: 0.3}\n")
    assert main(["finetune", "--out", str(tmp_path / "g"), "--config", str(config), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no --init" in err[0]
    # the observation is the env's and the action whole, so the demos' BC term and GAIL's reward apply
    FinetuneConfig(residual=OVER, regulariser=RegulariserConfig(kind="bc"))


def _edit_card(path: Path, out: Path, edit: Callable[[dict[str, Any]], None]) -> Path:
    with zipfile.ZipFile(path) as zf:
        entries = [(i.filename, zf.read(i.filename)) for i in zf.infolist()]
    card = json.loads(dict(entries)["card.json"])
    edit(card)
    with zipfile.ZipFile(out, "w") as zf:
        for name, blob in entries:
            zf.writestr(name, json.dumps(card) if name == "card.json" else blob)
    return out


def _drop_weight(path: Path, out: Path, key: str) -> Path:
    with zipfile.ZipFile(path) as zf:
        entries = [(i.filename, zf.read(i.filename)) for i in zf.infolist()]
    state = th.load(io.BytesIO(dict(entries)["policy.pth"]), weights_only=True)
    del state[key]
    buf = io.BytesIO()
    th.save(state, buf)
    with zipfile.ZipFile(out, "w") as zf:
        for name, blob in entries:
            zf.writestr(name, buf.getvalue() if name == "policy.pth" else blob)
    return out


def test_the_card_describes_both_actors_and_hostile_variants_are_refused(
    clones: dict[str, Path], tmp_path: Path
) -> None:
    from demo_rl.policies.testing import tiny_residual_model

    good = tiny_residual_model(tmp_path / "good.zip", clones["mixture"], scale=0.3, correction_std=0.5)
    model = load_policy(good)
    assert model.card.to_json()["base_policy"]["action_head"] == "mixture"
    assert card_parameters(model.card) == sum(t.numel() for t in model.policy.state_dict().values())
    plain = load_policy(clones["mixture"])
    assert card_parameters(model.card) > card_parameters(plain.card)  # both parts counted
    assert "base_policy" not in plain.card.to_json()
    edits: dict[str, tuple[Callable[[dict[str, Any]], None], str]] = {
        "no_base": (lambda c: c.pop("base_policy"), "base_policy: missing"),
        "null_base": (lambda c: c.update(base_policy=None), "base_policy: missing"),
        "base_not_mapping": (lambda c: c.update(base_policy=[16]), "base_policy: not a mapping"),
        "base_unknown": (lambda c: c["base_policy"].update(gain=2), "base_policy.gain: unknown field"),
        "base_huge": (
            lambda c: c["base_policy"].update(net_arch=[4096] * 8),
            "base_policy.net_arch .* over the budget",
        ),
        "base_wide": (lambda c: c["base_policy"].update(net_arch=[5000]), "base_policy.net_arch"),
        "base_other_shape": (lambda c: c["base_policy"].update(net_arch=[17]), "base.weight_0 has shape"),
        "base_gaussian": (lambda c: c["base_policy"].update(action_head="gaussian"), "base.weight_1 has shape"),
        "mixture_head": (lambda c: c["policy"].update(action_head="mixture"), "a gaussian correction head"),
        "no_residual": (lambda c: c.update(residual=None), "base_policy: only a residual over its start policy"),
        "heuristic": (lambda c: c["residual"].update(base="heuristic"), "base_policy: only a residual"),
        "bad_base": (
            lambda c: (c["residual"].update(base="clone"), c.pop("base_policy")),
            "residual.base: .clone. is not one of",
        ),
        "bad_scale": (lambda c: c["residual"].update(scale=5.0), "residual.scale"),
    }
    for name, (edit, message) in edits.items():
        with pytest.raises(ModelError, match=message):
            load_policy(_edit_card(good, tmp_path / f"{name}.zip", edit))
    plain_with_base = _edit_card(clones["gaussian"], tmp_path / "pb.zip", lambda c: c.update(base_policy=c["policy"]))
    with pytest.raises(ModelError, match="base_policy: only a residual"):
        load_policy(plain_with_base)
    for key in ("mlp_extractor.policy_net.base.bias_1", "action_net.linear.weight"):
        with pytest.raises(ModelError, match="lacks"):
            load_policy(_drop_weight(good, tmp_path / "dropped.zip", key))


@pytest.mark.parametrize("kind", ["bc", "kl"])
def test_the_bc_and_kl_terms_train_the_correction_only(kind: str, clones: dict[str, Path], tmp_path: Path) -> None:
    """The observation is the env's and the action whole, so both regularisers apply as for a plain run (the
    updates differ from the same run's without the term); the base stays the clone's."""
    rng = np.random.default_rng(0)
    demos = (rng.uniform(-1, 1, (300, 23)).astype(np.float32), rng.uniform(-1, 1, (300, 2)).astype(np.float32))
    reg = RegulariserConfig(kind=kind, strength=1.0, fade_steps=0, batch_size=64)  # type: ignore[arg-type]
    runs = {}
    for name, r in (("with", reg), ("without", RegulariserConfig())):
        cfg = _cfg(steps=384, warmup=WarmupConfig(rollouts=1), regulariser=r)
        out = finetune(cfg, _cur(), tmp_path / name, init=clones["gaussian"], demos=demos, **QUIET)
        runs[name] = load_policy(out).policy
    clone = load_policy(clones["gaussian"]).policy
    for policy in runs.values():
        assert th.equal(policy.base.layers()[-1][0], clone.action_net.weight)
        assert float(policy.action_net.linear.weight.abs().max()) > 0
    assert not th.equal(runs["with"].action_net.linear.weight, runs["without"].action_net.linear.weight)
