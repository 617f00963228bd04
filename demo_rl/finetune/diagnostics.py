"""Why PPO does (not) improve a policy: the numbers every fine-tuning run records (issue 23).

Every run logs them; they cost a forward pass over each rollout and a second set of evaluation episodes.

* Per rollout, in ``progress.csv``, ``progress.jsonl`` and TensorBoard (:data:`DIAG_FIELDS`), measured on the
  rollout's observations with the policy that collected it, i.e. before the rollout's update:

  - ``diag/explained_variance``: 1 − Var(returns − values) / Var(returns) of the critic's values on the rollout
    (SB3's ``train/explained_variance`` of the same rollout). Near 0 or below, the advantages PPO follows are noise.
  - ``diag/action_std``: the RMS distance of a sampled action from the deterministic one, mean over the action
    dimensions (and observations), in the policy's action units. A Gaussian head: its std. A mixture head: the
    components' std plus the spread of the other components' means around the chosen one
    (:meth:`~demo_rl.policies.mixture.GaussianMixtureDistribution.spread_around_mode`).
  - ``diag/kl_to_start``: KL(start policy ‖ current policy), the mean over the observations. The start policy is
    the ``--init`` policy as training began (after ``init_std``), frozen: the KL regulariser's reference
    (:meth:`~demo_rl.finetune.ppo.DemoPPO.snapshot_reference_policy`). Exact for a Gaussian head, a seeded
    one-sample estimate for a mixture. NaN without a start policy (from scratch, unless the KL regulariser pulls
    toward the fresh policy).
  - ``diag/critic_warmup``: 1 if the rollout's update is a value-only warm-up update, else 0.

* Per evaluation (``eval_every``), in ``eval.csv`` (:data:`EVAL_FIELDS`): the deterministic policy and the
  sampled one on the same held-out maps and seeds (the sampled actions' noise is seeded by the map's seed, so the
  same weights give the same row, and a run's training RNGs are untouched).

* :func:`summarise` → ``diagnostics.json`` at the end of the run, read from those two files (so a resumed run's
  is an uninterrupted run's), and :func:`summary_lines` printed.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import explained_variance

from demo_rl.agents.spec import EvaluationSpec
from demo_rl.finetune.config import FinetuneConfig

DIAG_FIELDS = ("diag/explained_variance", "diag/action_std", "diag/kl_to_start", "diag/critic_warmup")
"""The per-rollout diagnostics (columns of ``progress.csv`` and ``progress.jsonl``, TensorBoard scalars)."""

EVAL_FIELDS = (
    "steps",
    "success_rate",
    "mean_time_s",
    "finished_time_s",
    "sampled_success_rate",
    "sampled_mean_time_s",
    "sampled_finished_time_s",
    "success_gap",
    "time_gap_s",
)
"""The columns of ``eval.csv``: the deterministic policy's success rate, mean time (a DNF counts as the time
limit) and mean time of the finished episodes (NaN if none finished), the same of the sampled policy, the success
gap (deterministic − sampled) and the time gap (sampled − deterministic mean time)."""


class SampledActions:
    """A model whose ``predict`` samples its actions whatever ``deterministic`` says (the evaluation agents
    always ask for deterministic ones)."""

    def __init__(self, model: Any) -> None:
        self.model = model
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """The model's sampled action for ``observation``."""
        action, next_state = self.model.predict(observation, state, episode_start, deterministic=False)
        return np.asarray(action), next_state


def held_out_spec(cfg: FinetuneConfig) -> EvaluationSpec:
    """The learning curve's held-out maps: ``eval_episodes`` maps at ``eval_difficulty``, map ``k`` drawn by the
    env at its reset with seed ``eval_seed + k`` (the ablations' held-out protocol)."""
    return EvaluationSpec(
        random_maps=cfg.eval_episodes,
        difficulty=cfg.eval_difficulty,
        seed=cfg.eval_seed,
        random_draw="reset-seed",
        time_limit_s=cfg.eval_time_limit_s,
    )


def _score(agent: Any, cfg: FinetuneConfig) -> tuple[float, float, float]:
    """Success rate, mean time (DNF = the time limit) and mean time of the finished episodes of ``agent`` (a
    batch agent) on the held-out maps, all in one batch."""
    from demo_rl.agents.evaluator import run_spec

    wins, times, finished = 0, [], []
    for ep in run_spec(held_out_spec(cfg), cfg.vehicle, agent, observation=cfg.observation):
        info = ep.rollout.info
        wins += int(info["success"])
        times.append(float(info["time_s"]) if info["success"] else cfg.eval_time_limit_s)
        if info["success"]:
            finished.append(float(info["time_s"]))
        ep.close()
    return wins / cfg.eval_episodes, float(np.mean(times)), float(np.mean(finished)) if finished else math.nan


def evaluate_held_out(model: Any, cfg: FinetuneConfig) -> dict[str, float]:
    """The deterministic and the sampled policy of ``model`` on the held-out maps: the :data:`EVAL_FIELDS` but
    ``steps``. The deterministic episodes run in one batch with one exact forward pass per step; the sampled ones
    side by side too, each drawing its noise from its own torch stream seeded with its reset seed (one
    observation at a time, so the noise is what a sequential loop draws)."""
    from demo_rl.agents import model_agent
    from demo_rl.agents.batched import PerEnvAgents, batched

    det = _score(batched(model_agent(model, cfg.residual)), cfg)
    sampled = PerEnvAgents(lambda env: model_agent(SampledActions(model), cfg.residual), torch_seeded=True)
    smp = _score(sampled, cfg)
    row = {
        "success_rate": det[0],
        "mean_time_s": det[1],
        "finished_time_s": det[2],
        "sampled_success_rate": smp[0],
        "sampled_mean_time_s": smp[1],
        "sampled_finished_time_s": smp[2],
        "success_gap": det[0] - smp[0],
        "time_gap_s": smp[1] - det[1],
    }
    return {k: round(v, 6) for k, v in row.items()}


def action_spread(policy: Any, obs: th.Tensor) -> float:
    """``diag/action_std`` of ``policy`` on ``obs``: the RMS distance of a sampled action from the deterministic
    one, mean over the action dimensions and the observations."""
    from demo_rl.policies.mixture import GaussianMixtureDistribution

    with th.no_grad():
        dist = policy.get_distribution(obs)
        if isinstance(dist, GaussianMixtureDistribution):
            return float(dist.spread_around_mode().mean())
        return float(dist.distribution.stddev.mean())


def rollout_diagnostics(model: Any) -> dict[str, float]:
    """The :data:`DIAG_FIELDS` of the rollout in ``model.rollout_buffer`` (full, returns computed)."""
    from demo_rl.policies.mixture import kl_estimate

    buf = model.rollout_buffer
    obs = th.as_tensor(buf.observations.reshape(-1, *buf.obs_shape), dtype=th.float32)
    kl = math.nan
    reference = getattr(model, "_reference_policy", None)
    if reference is not None:
        with th.no_grad(), th.random.fork_rng(devices=[]):  # a mixture's estimate samples: seeded, RNG untouched
            th.manual_seed(int(model.seed or 0) + int(model.num_timesteps))
            kl = float(kl_estimate(reference, model.policy, obs))
    warmup = bool(model.in_warmup()) if hasattr(model, "in_warmup") else False
    return {
        "diag/explained_variance": float(explained_variance(buf.values.flatten(), buf.returns.flatten())),
        "diag/action_std": action_spread(model.policy, obs),
        "diag/kl_to_start": kl,
        "diag/critic_warmup": float(warmup),
    }


class DiagnosticsCallback(BaseCallback):
    """Computes :func:`rollout_diagnostics` at every rollout's end (before the progress row is written, which
    takes :meth:`row`), logs them to TensorBoard and says when the critic warm-up ends."""

    def __init__(self, echo: Any = None) -> None:
        super().__init__()
        self.echo = echo
        self.latest: dict[str, float] = {}

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        self.latest = rollout_diagnostics(self.model)
        for key, value in self.latest.items():
            if math.isfinite(value):
                self.logger.record(key, value)
        rollouts = int(getattr(self.model, "warmup_rollouts", 0))
        if rollouts > 0 and int(getattr(self.model, "_rollouts_trained", -1)) == rollouts and self.echo is not None:
            self.echo(
                f"critic warm-up done after {rollouts} rollouts: explained variance "
                f"{self.latest['diag/explained_variance']:.3f} on the first rollout the actor learns from"
            )

    def row(self) -> dict[str, float]:
        """The last rollout's diagnostics (empty before the first)."""
        return dict(self.latest)


def _number(value: Any) -> float | None:
    """A finite float, or None (JSON has no NaN)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _eval_rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        row: dict[str, Any] = {"steps": int(r["steps"])}
        row.update({k: _number(v) for k, v in r.items() if k != "steps"})
        out.append(row)
    return out


def summarise(run_dir: Path, cfg: FinetuneConfig) -> dict[str, Any]:
    """The run's diagnostics summary (``diagnostics.json``), from ``progress.jsonl`` and ``eval.csv``.

    Keys: ``steps`` and ``rollouts`` logged; ``warmup_rollouts``; ``explained_variance`` at the ``first_rollout``,
    ``after_warmup`` (the first rollout whose update trains the actor: its values come from the warmed-up critic)
    and at the ``end`` (the last rollout); ``action_std`` and ``kl_to_start`` at the ``start`` (the first rollout)
    and the ``end``; ``evaluations`` (every row of ``eval.csv``) and ``first_evaluation`` / ``last_evaluation``.
    A value that is not a finite number (no start policy, no finished episode, a run from before these columns)
    is null.
    """
    progress = run_dir / "progress.jsonl"
    lines = progress.read_text().splitlines() if progress.exists() else []
    rows = [json.loads(line) for line in lines if line.strip()]
    diag = [r for r in rows if "diag/explained_variance" in r]
    learning = [r for r in diag if not r.get("diag/critic_warmup")]

    def at(row: dict[str, Any] | None, key: str) -> float | None:
        return None if row is None else _number(row.get(key))

    first, last = (diag[0], diag[-1]) if diag else (None, None)
    evaluations = _eval_rows(run_dir / "eval.csv")
    return {
        "steps": int(rows[-1]["steps"]) if rows else 0,
        "rollouts": len(rows),
        "warmup_rollouts": cfg.warmup.rollouts,
        "explained_variance": {
            "first_rollout": at(first, "diag/explained_variance"),
            "after_warmup": at(learning[0] if learning else None, "diag/explained_variance"),
            "end": at(last, "diag/explained_variance"),
        },
        "action_std": {"start": at(first, "diag/action_std"), "end": at(last, "diag/action_std")},
        "kl_to_start": {"start": at(first, "diag/kl_to_start"), "end": at(last, "diag/kl_to_start")},
        "evaluations": evaluations,
        "first_evaluation": evaluations[0] if evaluations else None,
        "last_evaluation": evaluations[-1] if evaluations else None,
    }


def _fmt(x: float | None, spec: str = ".3f", unit: str = "") -> str:
    return "n/a" if x is None else f"{format(x, spec)}{unit}"


def summary_lines(summary: dict[str, Any]) -> list[str]:
    """A few lines that say what :func:`summarise` found."""
    ev, std, kl = summary["explained_variance"], summary["action_std"], summary["kl_to_start"]
    w = summary["warmup_rollouts"]
    kl_text = f"{_fmt(kl['start'], '.4f')} → {_fmt(kl['end'], '.4f')}"
    if kl["start"] is None:
        kl_text = "n/a (no start policy)"
    lines = [
        f"diagnostics: critic explained variance {_fmt(ev['after_warmup'])} "
        + (f"after the {w}-rollout warm-up" if w else "on the first rollout")
        + f", {_fmt(ev['end'])} at the end",
        f"diagnostics: action std {_fmt(std['start'])} → {_fmt(std['end'])}, KL to the start policy {kl_text}",
    ]
    for name in ("first_evaluation", "last_evaluation"):
        e = summary[name]
        if e is None:
            continue
        lines.append(
            f"diagnostics: held-out at step {e['steps']}: success {_fmt(e.get('success_rate'), '.2f')} "
            f"deterministic, {_fmt(e.get('sampled_success_rate'), '.2f')} sampled; mean time "
            f"{_fmt(e.get('mean_time_s'), '.1f', ' s')} vs {_fmt(e.get('sampled_mean_time_s'), '.1f', ' s')}"
        )
        if summary["first_evaluation"] is summary["last_evaluation"]:
            break
    return lines


__all__ = [
    "DIAG_FIELDS",
    "EVAL_FIELDS",
    "DiagnosticsCallback",
    "SampledActions",
    "action_spread",
    "evaluate_held_out",
    "rollout_diagnostics",
    "summarise",
    "summary_lines",
]
