"""HG-DAgger (Kelly et al. 2019): train a policy on the corrections a person made while it drove.

``demo-rl record --assist MODEL`` lets the policy drive and the person take the wheel where it goes wrong;
every step stores who drove (``interventions``). HG-DAgger's data are the states where the human expert had
the wheel, labelled with the expert's actions: here the applied (keyboard) actions of the intervention steps of
every assisted file, aggregated across sessions, plus, if given, the original demonstrations. The ``--init``
policy (its card and weights, never unpickled) is rebuilt as the PPO model pretraining builds, trained with the
BC loss on the aggregate (:func:`~demo_rl.pretrain.dagger.fit_epochs`), and saved with a card, so the loop is
watch → take over where it fails → retrain → watch.

The last steps of an intervention in which the person held no key are the 1 s hand-back wait (the person has
let go and waits for the agent): they are left out of the labels unless ``keep_handback_wait``; keyless steps
between two key presses of one intervention (coasting) stay in.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.config import to_dict
from demo_rl.errors import ConfigError, DemoFileError
from demo_rl.pretrain.config import PretrainConfig
from demo_rl.runinfo import file_sha256, run_metadata, write_json

DATA_NAME = "hg_dagger_data.npz"
"""The run folder's aggregated labels: ``obs`` and ``acts`` (``finetune --demos`` takes it)."""


def label_mask(interventions: np.ndarray, key_states: np.ndarray | None, keep_handback_wait: bool) -> np.ndarray:
    """The steps whose applied action is a label: intervention steps, less the steps of each intervention after
    its last held key (the hand-back wait) unless ``keep_handback_wait`` (or no key states were recorded)."""
    mask = np.asarray(interventions, dtype=bool).copy()
    if keep_handback_wait or key_states is None:
        return mask
    held = np.asarray(np.asarray(key_states).reshape(len(mask), -1).any(axis=1), dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        pressed = np.flatnonzero(held[start:stop])
        mask[start + (pressed[-1] + 1 if pressed.size else 0) : stop] = False
    return mask


@dataclasses.dataclass(frozen=True)
class Corrections:
    """The labelled states of the assisted files."""

    obs: np.ndarray
    """``(N, obs_dim)`` the policy's observations where the person drove."""
    acts: np.ndarray
    """``(N, act_dim)`` the person's actions there."""
    files: list[dict[str, Any]]
    """Per file: path, sha256, episodes, steps, intervention steps, labelled steps."""
    agent_obs: np.ndarray
    """Observations where the agent drove (to measure how much training moved the policy elsewhere)."""


def load_corrections(
    paths: Sequence[str | Path], vehicle: str, observation: Any, keep_handback_wait: bool
) -> Corrections:
    """The intervention steps of assisted demo files, observed as the policy observes (``observation``).

    Raises:
        DemoFileError: a file that cannot be read, is for another env, was not recorded with ``--assist``, or
            holds no intervention step.
    """
    from demo_rl.pretrain.dataset import load_checked, with_clock, zero_lidar

    if not paths:
        raise DemoFileError("hg-dagger needs assisted demo files (--demos), recorded with record --assist")
    obs_parts, act_parts, agent_parts, files = [], [], [], []
    for path in paths:
        demos = load_checked([path], vehicle)
        if not demos.metadata.assisted:
            raise DemoFileError(
                f"{path}: has no interventions (it was not recorded with record --assist); give demos without "
                "interventions with --original-demos"
            )
        layout = demos.metadata.observation_layout
        inter = labelled = 0
        for ep in demos.episodes:
            assert ep.interventions is not None
            traj = with_clock(ep.to_trajectory(), layout, observation)
            obs = np.asarray(traj.obs[:-1], dtype=np.float32)
            if not observation.lidar:
                zero_lidar(obs, layout)
            mask = label_mask(ep.interventions, ep.key_states, keep_handback_wait)
            obs_parts.append(obs[mask])
            act_parts.append(np.asarray(ep.actions, dtype=np.float32)[mask])
            agent_parts.append(obs[~np.asarray(ep.interventions, dtype=bool)])
            inter += int(np.sum(ep.interventions))
            labelled += int(mask.sum())
        if inter == 0:
            raise DemoFileError(f"{path}: holds no intervention step (the person never took the wheel)")
        files.append(
            {
                "path": str(path),
                "sha256": file_sha256(path),
                "episodes": demos.num_episodes,
                "steps": demos.num_steps,
                "intervention_steps": inter,
                "labelled_steps": labelled,
            }
        )
    return Corrections(
        obs=np.concatenate(obs_parts),
        acts=np.concatenate(act_parts),
        files=files,
        agent_obs=np.concatenate(agent_parts),
    )


def _mse(policy: Any, obs: np.ndarray, acts: np.ndarray) -> float | None:
    import torch as th

    from demo_rl.pretrain.bc import evaluate_clone

    if not len(obs):
        return None
    return evaluate_clone(policy, th.as_tensor(obs), th.as_tensor(acts))["action_mse"]


def _actions(policy: Any, obs: np.ndarray) -> np.ndarray:
    import torch as th

    with th.no_grad():
        return policy.get_distribution(th.as_tensor(obs)).mode().clamp(-1, 1).numpy()


def pretrain_hg_dagger(
    cfg: PretrainConfig,
    demo_paths: Sequence[str | Path],
    out: str | Path,
    *,
    original_demos: Sequence[str | Path] = (),
    echo: Callable[[str], None] = print,
) -> Path:
    """Train ``cfg.hg_dagger.init`` on the corrections of ``demo_paths`` (and ``original_demos``); returns the
    path of ``policy.zip``.

    Raises:
        ConfigError: no ``init``, a residual or ensemble init, or a run folder that already holds a policy.
        ModelError: an init model that cannot be read or is for another vehicle.
        DemoFileError: a demo file without interventions (see :func:`load_corrections`).
    """
    import torch as th
    from imitation.algorithms.bc import BehaviorCloningLossCalculator
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.registration import env_class
    from demo_rl.policies.card import check_card_fits
    from demo_rl.policies.loader import load_policy, policy_file
    from demo_rl.pretrain.dagger import fit_epochs
    from demo_rl.pretrain.dataset import load_demo_arrays
    from demo_rl.pretrain.run import evaluate_on_maps, make_model, save_policy

    hg = cfg.hg_dagger
    run_dir = Path(out)
    if (run_dir / "policy.zip").exists():
        raise ConfigError(f"{run_dir} already holds a pretrained policy; choose another --out")
    if not hg.init:
        raise ConfigError("hg-dagger needs the policy to correct (--init MODEL)")
    init_path = policy_file(hg.init)
    loaded = load_policy(init_path, str(init_path))
    card = loaded.card
    check_card_fits(card, str(init_path), vehicle=cfg.vehicle)
    if card.residual.enabled:
        raise ConfigError(f"{init_path}: hg-dagger trains plain policies; a residual model is not supported")
    cfg = dataclasses.replace(cfg, ppo=card.policy, observation=card.observation)
    data = load_corrections(demo_paths, cfg.vehicle, card.observation, hg.keep_handback_wait)
    obs, acts = data.obs, data.acts
    original = None
    if original_demos:
        original = load_demo_arrays(original_demos, cfg.vehicle, card.observation)
        obs, acts = np.concatenate([obs, original[0]]), np.concatenate([acts, original[1]])
    if obs.shape[1:] != tuple(loaded.observation_space.shape):
        raise DemoFileError(
            f"the demos' observations {obs.shape[1:]} do not fit the policy's {loaded.observation_space.shape}"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    th.set_num_threads(cfg.ppo.torch_threads)
    th.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    write_json(run_dir / "config.json", to_dict(cfg))
    n_labels = len(data.obs)
    meta = run_metadata(
        seed=cfg.seed,
        method=cfg.method,
        init={"spec": hg.init, "path": str(init_path), "sha256": file_sha256(init_path)},
        demo_files=data.files,
        intervention_steps=sum(f["intervention_steps"] for f in data.files),
        labelled_steps=n_labels,
        handback_wait=("kept" if hg.keep_handback_wait else "left out of the labels"),
        original_demos=[{"path": str(p), "sha256": file_sha256(p)} for p in original_demos],
        original_steps=0 if original is None else len(original[0]),
    )
    write_json(run_dir / "meta.json", meta)
    cls = env_class(cfg.vehicle)
    venv = DummyVecEnv([lambda: Monitor(cls(map=None, observation=cfg.observation))])
    model = make_model(cfg, venv)
    model.policy.load_state_dict(loaded.policy.state_dict())
    policy = model.policy
    log_std = policy.log_std.detach().clone()
    before = {"labels": _mse(policy, data.obs, data.acts), "agent_states": _actions(policy, data.agent_obs)}
    loss_fn = BehaviorCloningLossCalculator(ent_weight=cfg.bc.ent_weight, l2_weight=cfg.bc.l2_weight)
    optimiser = th.optim.Adam(policy.parameters(), lr=cfg.bc.learning_rate)
    loss = fit_epochs(policy, optimiser, loss_fn, obs, acts, hg.epochs, cfg.bc.batch_size, rng)
    with th.no_grad():
        policy.log_std.copy_(log_std)  # the init's exploration std: fine-tuning continues from it
    np.savez_compressed(run_dir / DATA_NAME, obs=obs, acts=acts)
    after_agent = _actions(policy, data.agent_obs)
    drift = float(np.mean((after_agent - before["agent_states"]) ** 2)) if len(after_agent) else None
    metrics: dict[str, Any] = {
        "method": cfg.method,
        "hg_dagger": {
            "epochs": hg.epochs,
            "training_steps": len(obs),
            "labelled_steps": n_labels,
            "bc_loss": loss,
            "label_action_mse": {"before": before["labels"], "after": _mse(policy, data.obs, data.acts)},
            "agent_state_action_change_mse": drift,
        },
    }
    policy_path = run_dir / "policy.zip"
    save_policy(model, cfg, policy_path)
    metrics["validation_maps"] = evaluate_on_maps(
        model, cfg.vehicle, cfg.eval_maps, seed=cfg.seed, observation=cfg.observation
    )
    write_json(run_dir / "metrics.json", metrics)
    m = metrics["hg_dagger"]["label_action_mse"]
    echo(
        f"HG-DAgger: {n_labels} labelled steps of {len(data.files)} file(s)"
        + (f" + {len(original[0])} original demo steps" if original is not None else "")
        + f"; action MSE on the corrections {m['before']:.3f} → {m['after']:.3f}"
    )
    venv.close()
    return policy_path


__all__ = ["DATA_NAME", "Corrections", "label_mask", "load_corrections", "pretrain_hg_dagger"]
