"""Small model zips for tests (shipped in the package, as imitation ships ``imitation.testing``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from demo_rl.envs.config import ObservationConfig
from demo_rl.policies.card import ModelCard
from demo_rl.policies.loader import save_model
from demo_rl.policies.ppo import PPOConfig, make_ppo
from demo_rl.policies.residual import ResidualConfig, ResidualWrapper
from demo_rl.vehicles import DEFAULT_VEHICLE


def tiny_model(
    path: str | Path,
    vehicle: str = DEFAULT_VEHICLE,
    *,
    observation: ObservationConfig | None = None,
    residual: ResidualConfig | None = None,
    ppo: PPOConfig | None = None,
    seed: int = 0,
    train_steps: int = 0,
    env_kwargs: dict[str, Any] | None = None,
) -> Path:
    """An (optionally briefly trained) PPO model zip with its card, for ``vehicle`` on map C.

    Args:
        path: where to write it.
        vehicle: ``car`` or ``drone``.
        observation: what it observes (default: the env's default).
        residual: a residual setting (the model then observes the base action too).
        ppo: the architecture (default: one hidden layer of 8 units, 64-step rollouts).
        seed: the model's seed.
        train_steps: PPO steps to train before saving (0: the fresh policy).
        env_kwargs: more env keyword arguments.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.registration import env_class

    obs = observation or ObservationConfig()
    cfg = ppo or PPOConfig(n_envs=1, n_steps=64, batch_size=64, net_arch=(8,))
    res = residual or ResidualConfig()

    def make() -> Any:
        env: Any = env_class(vehicle)(map="C", observation=obs, **(env_kwargs or {}))
        return ResidualWrapper(env, res) if res.enabled else env

    venv = DummyVecEnv([make])
    model = make_ppo(cfg, venv, seed)
    if train_steps:
        model.learn(total_timesteps=train_steps)
    card = ModelCard.for_model(model, vehicle, obs, cfg, res, recipe={"stage": "test"})
    out = save_model(model, path, card)
    venv.close()
    return out


def tiny_residual_model(
    path: str | Path, init: str | Path, *, scale: float = 0.3, correction_std: float = 0.0, seed: int = 0
) -> Path:
    """A residual model over the frozen model zip ``init`` (:mod:`demo_rl.policies.frozen_base`), untrained: its
    correction's output layer zero, or drawn with std ``correction_std`` (so that tests see a correction)."""
    from dataclasses import replace

    import numpy as np
    import torch as th
    from stable_baselines3.common.vec_env import DummyVecEnv

    from demo_rl.envs.registration import env_class
    from demo_rl.policies.frozen_base import start_from
    from demo_rl.policies.loader import load_policy
    from demo_rl.policies.ppo import FrozenBase

    src = load_policy(init)
    vehicle, obs = src.card.vehicle, src.card.observation
    ppo = replace(src.card.policy, action_head="gaussian", n_envs=1, n_steps=64, batch_size=64)
    venv = DummyVecEnv([lambda: env_class(vehicle)(map="C", observation=obs)])
    model = make_ppo(ppo, venv, seed, base=FrozenBase(src.card.policy, scale))
    start_from(model.policy, src.policy, str(init))
    if correction_std:
        weight = model.policy.action_net.linear.weight
        drawn = np.random.default_rng(seed).normal(0.0, correction_std, size=tuple(weight.shape))
        with th.no_grad():
            weight.copy_(th.as_tensor(drawn, dtype=th.float32))
    residual = ResidualConfig(base="init", scale=scale)
    card = ModelCard.for_model(model, vehicle, obs, ppo, residual, recipe={"stage": "test"})
    out = save_model(model, path, card)
    venv.close()
    return out
