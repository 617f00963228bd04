"""The Gaussian-mixture action head: its distribution, BC on two-mode labels, save/load and fine-tuning."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch as th
from imitation.algorithms.bc import BehaviorCloningLossCalculator
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from demo_rl.envs.car import CarMazeEnv
from demo_rl.errors import ConfigError, ModelError
from demo_rl.finetune.config import FinetuneConfig, PPOConfig, RegulariserConfig, WarmupConfig
from demo_rl.finetune.curriculum import Curriculum, Lesson
from demo_rl.finetune.train import finetune
from demo_rl.policies.mixture import (
    GaussianMixtureDistribution,
    MixtureActorCriticPolicy,
    component_weights,
    kl_estimate,
)
from demo_rl.policies.ppo import make_ppo
from demo_rl.pretrain.dagger import fit_epochs

MIX = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=2, net_arch=(64, 64), action_head="mixture")
GAUSS = PPOConfig(n_envs=1, n_steps=64, batch_size=64, n_epochs=2, net_arch=(64, 64))


def _model(ppo: PPOConfig, seed: int = 0):  # type: ignore[no-untyped-def]
    return make_ppo(ppo, DummyVecEnv([lambda: CarMazeEnv(map="C")]), seed)


def test_distribution_mode_and_log_prob() -> None:
    dist = GaussianMixtureDistribution(action_dim=2, n_components=2)
    # logits (0, log 3): component 1 has weight 3/4; means (−1, 1) and (0.8, −0.8); std e^-1.
    params = th.tensor([[0.0, math.log(3.0), -1.0, 1.0, 0.8, -0.8]])
    log_std = th.full((2, 2), -1.0)
    dist.proba_distribution(params, log_std)
    assert th.allclose(dist.mode(), th.tensor([[0.8, -0.8]]))
    a = th.tensor([[0.5, 0.0]])
    normal = th.distributions.Normal(th.tensor([[-1.0, 1.0], [0.8, -0.8]]), math.exp(-1.0))
    per_component = normal.log_prob(a).sum(-1) + th.log(th.tensor([0.25, 0.75]))
    assert th.allclose(dist.log_prob(a), th.logsumexp(per_component, -1))
    assert dist.entropy() is None
    th.manual_seed(0)
    samples = th.cat([dist.sample() for _ in range(4000)])
    assert float((samples[:, 0] > 0).float().mean()) == pytest.approx(0.75, abs=0.03)
    with pytest.raises(ValueError, match="at least 2"):
        GaussianMixtureDistribution(2, 1)


def test_config_builds_the_mixture_policy_and_rejects_one_component() -> None:
    policy = _model(MIX).policy
    assert isinstance(policy, MixtureActorCriticPolicy) and tuple(policy.log_std.shape) == (2, 2)
    # The components start apart (else they would get the same gradients for ever).
    means = policy.action_net.bias.detach()[2:].reshape(2, 2)
    assert th.all(means[1] - means[0] > 0.9)
    assert not isinstance(_model(GAUSS).policy, MixtureActorCriticPolicy)
    with pytest.raises(ConfigError, match="mixture_components"):
        PPOConfig(action_head="mixture", mixture_components=1)


def _two_mode_labels(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One observation with two labels, half (1, −1) and half (−1, 1): a three-point turn's two halves."""
    obs = np.tile(rng.normal(size=(1, 22)).astype(np.float32), (n, 1))
    sign = np.where(rng.random(n) < 0.5, 1.0, -1.0).astype(np.float32)
    acts = np.stack([sign, -sign], axis=1) + rng.normal(0, 0.05, size=(n, 2)).astype(np.float32)
    return obs, np.clip(acts, -1, 1).astype(np.float32)


@pytest.mark.parametrize("ppo, decided", [(GAUSS, False), (MIX, True)])
def test_bc_on_two_mode_labels_gaussian_averages_mixture_commits(ppo: PPOConfig, decided: bool) -> None:
    rng = np.random.default_rng(0)
    obs, acts = _two_mode_labels(2048, rng)
    policy = _model(ppo).policy
    optimiser = th.optim.Adam(policy.parameters(), lr=1e-3)
    fit_epochs(policy, optimiser, BehaviorCloningLossCalculator(0.0, 0.0), obs, acts, 15, 256, rng)
    action = policy.predict(obs[:1], deterministic=True)[0][0]
    if decided:
        # The mode is one of the two halves, and the weights say the labels were half and half.
        assert abs(action[0]) > 0.8 and np.sign(action[1]) == -np.sign(action[0])
        assert component_weights(policy, obs[:1])[0] == pytest.approx([0.5, 0.5], abs=0.1)
    else:
        assert abs(action[0]) < 0.2  # the mean of the two halves: standing still


def test_mixture_model_saves_loads_and_finetunes_with_a_kl_pull(tmp_path: Path) -> None:
    from demo_rl.envs.config import ObservationConfig
    from demo_rl.policies.card import ModelCard
    from demo_rl.policies.loader import load_policy, save_model

    model = _model(MIX, seed=1)
    path = tmp_path / "mix.zip"
    save_model(model, path, ModelCard.for_model(model, "car", ObservationConfig(), MIX))
    loaded = load_policy(path)  # rebuilt from the card, weights only: the same head
    assert isinstance(loaded.policy, MixtureActorCriticPolicy) and loaded.card.policy.mixture_components == 2
    assert isinstance(PPO.load(path, device="cpu").policy, MixtureActorCriticPolicy)  # SB3 still opens the zip
    obs = np.random.default_rng(0).normal(size=(5, 22)).astype(np.float32)
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    # The sampled KL is exactly 0 against itself and positive against a moved policy.
    t = th.as_tensor(obs)
    assert float(kl_estimate(model.policy, loaded.policy, t)) == pytest.approx(0.0, abs=1e-6)
    with th.no_grad():
        loaded.policy.action_net.bias[2:] += 0.5
    th.manual_seed(0)
    assert float(th.stack([kl_estimate(model.policy, loaded.policy, t) for _ in range(50)]).mean()) > 0.1
    # Fine-tuning from the mixture clone, with the KL pull; a Gaussian fine-tuning config is refused.
    cur = Curriculum(lessons=(Lesson("a", 0.0),))
    ppo = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, net_arch=(64, 64), action_head="mixture")
    kl = RegulariserConfig(kind="kl", strength=1.0, fade_steps=1000)
    cfg = FinetuneConfig(  # no critic warm-up (an --init run's default of 5 rollouts would be all 256 steps)
        steps=256,
        seed=0,
        ppo=ppo,
        regulariser=kl,
        warmup=WarmupConfig(rollouts=0),
        checkpoint_every=256,
        observation=ObservationConfig(),
    )
    out = finetune(cfg, cur, tmp_path / "ft", init=path, progress_bar=False, echo=lambda s: None)
    tuned = load_policy(out)
    assert isinstance(tuned.policy, MixtureActorCriticPolicy)
    assert not th.equal(tuned.policy.action_net.weight, model.policy.action_net.weight)
    gauss = FinetuneConfig(steps=256, seed=0, ppo=GAUSS, checkpoint_every=256, observation=ObservationConfig())
    with pytest.raises(ModelError, match="the model has a mixture action head, this run a gaussian one"):
        finetune(gauss, cur, tmp_path / "bad", init=path, progress_bar=False, echo=lambda s: None)
    assert not (tmp_path / "bad").exists()


def test_dagger_trains_a_mixture_clone_end_to_end(tmp_path: Path) -> None:
    from demo_rl.pretrain.config import BCConfig, DAggerConfig, PretrainConfig
    from demo_rl.pretrain.run import pretrain

    dagger = DAggerConfig(
        rounds=1, expert_episodes=2, episodes_per_round=1, epochs_per_round=2, validation_maps=1, difficulty_max=0.3
    )
    cfg = PretrainConfig(method="dagger", ppo=MIX, bc=BCConfig(batch_size=64), dagger=dagger, eval_maps=("C",))
    path = pretrain(cfg, [], tmp_path / "run", progress_bar=False, echo=lambda s: None)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())["dagger"]
    assert len(metrics["learned_std"]) == 4  # (components × action dims), flattened
    from demo_rl.policies.loader import load_policy

    model = load_policy(path)
    assert isinstance(model.policy, MixtureActorCriticPolicy)
    assert np.allclose(np.exp(model.policy.log_std.detach().numpy()), 0.15)
