"""A Gaussian-mixture action head for SB3's actor-critic: a policy that can choose between two manoeuvres.

A Gaussian policy trained by behaviour cloning predicts the mean of its labels. Where one observation has labels
with two modes, the mean is neither. The car's expert at a standstill in a tight spot says forward on one lock in
some labels and reverse on the other lock in others (the two halves of a three-point turn); the Gaussian clone
outputs about zero throttle and stays where it is. A mixture of K diagonal Gaussians, with weights and means
that depend on the observation, represents both modes. Its deterministic action is the mean of the most probable
component, so the clone commits to one half. The shipped car (``models/car.zip``) has three components.

The standard deviations are state-independent parameters of shape (K, action_dim), like SB3's ``log_std``, so
pretraining's post-BC std and fine-tuning's critic warm-up handle both heads the same way. The mixture has no
closed-form entropy (``entropy()`` is None: imitation's BC then drops its entropy term and PPO uses
−log π as its estimate) and no closed-form KL (:func:`kl_estimate` samples it).

Select it with ``ppo.action_head: mixture`` (``PPOConfig``); the model card records it, so the loader
(:mod:`demo_rl.policies.loader`) rebuilds the same head.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import get_action_dim
from torch import nn
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal


class GaussianMixtureDistribution(DiagGaussianDistribution):
    """K diagonal Gaussians over the action vector, mixed by observation-dependent weights.

    The action net outputs K mixture logits, then K × action_dim means. It subclasses SB3's
    ``DiagGaussianDistribution`` only so that ``ActorCriticPolicy`` builds and calls it through its Gaussian
    branch (``proba_distribution_net(latent_dim, log_std_init)`` and ``proba_distribution(params, log_std)``);
    every method is its own.

    Args:
        action_dim: size of the action vector.
        n_components: number of mixture components K (at least 2).
    """

    def __init__(self, action_dim: int, n_components: int) -> None:
        super().__init__(action_dim)
        if n_components < 2:
            raise ValueError(f"a mixture needs at least 2 components, got {n_components}")
        self.n_components = n_components
        self.distribution: MixtureSameFamily | None = None

    def proba_distribution_net(self, latent_dim: int, log_std_init: float = 0.0) -> tuple[nn.Module, nn.Parameter]:
        """The action net (K logits, then K × action_dim means) and the (K, action_dim) log std parameter."""
        k, d = self.n_components, self.action_dim
        net = nn.Linear(latent_dim, k * (d + 1))
        log_std = nn.Parameter(th.full((k, d), float(log_std_init)), requires_grad=True)
        return net, log_std

    def proba_distribution(self, mean_actions: th.Tensor, log_std: th.Tensor) -> GaussianMixtureDistribution:
        """Set the mixture from the action net's output ``mean_actions`` (logits and means) and ``log_std``."""
        k, d = self.n_components, self.action_dim
        logits = mean_actions[..., :k]
        means = mean_actions[..., k:].reshape(*mean_actions.shape[:-1], k, d)
        std = th.ones_like(means) * log_std.exp()
        components = Independent(Normal(means, std, validate_args=False), 1, validate_args=False)
        self.distribution = MixtureSameFamily(
            Categorical(logits=logits, validate_args=False), components, validate_args=False
        )
        return self

    def _mixture(self) -> MixtureSameFamily:
        if self.distribution is None:
            raise RuntimeError("proba_distribution() has not been called")
        return self.distribution

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        """log π(a | s) of each action (summed over its dimensions)."""
        return self._mixture().log_prob(actions)

    def entropy(self) -> th.Tensor | None:
        """None: a Gaussian mixture's entropy has no closed form."""
        return None

    def sample(self) -> th.Tensor:
        """An action from the mixture: a component by its weight, then that Gaussian."""
        return self._mixture().sample()

    def component_means(self) -> th.Tensor:
        """The components' means, shape (..., K, action_dim)."""
        components = self._mixture().component_distribution
        assert isinstance(components, Independent) and isinstance(components.base_dist, Normal)
        return components.base_dist.loc

    def mode(self) -> th.Tensor:
        """The mean of the most probable component (the deterministic action)."""
        best = self._mixture().mixture_distribution.logits.argmax(-1)
        means = self.component_means()
        index = best[..., None, None].expand(*best.shape, 1, self.action_dim)
        return means.gather(-2, index).squeeze(-2)

    def spread_around_mode(self) -> th.Tensor:
        """The RMS distance of a sampled action from the deterministic one (:meth:`mode`) per action dimension,
        shape (..., action_dim): √(Σ_k w_k (σ_k² + (μ_k − μ_mode)²)), the components' own noise plus the chance of
        drawing another component. For one component it is the Gaussian's std."""
        mixture = self._mixture()
        components = mixture.component_distribution
        assert isinstance(components, Independent) and isinstance(components.base_dist, Normal)
        normal = components.base_dist
        weights = mixture.mixture_distribution.probs[..., None]  # (..., K, 1)
        offset = normal.loc - self.mode()[..., None, :]
        return (weights * (normal.scale**2 + offset**2)).sum(-2).sqrt()

    def actions_from_params(
        self, mean_actions: th.Tensor, log_std: th.Tensor, deterministic: bool = False
    ) -> th.Tensor:
        self.proba_distribution(mean_actions, log_std)
        return self.get_actions(deterministic=deterministic)

    def log_prob_from_params(self, mean_actions: th.Tensor, log_std: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        actions = self.actions_from_params(mean_actions, log_std)
        return actions, self.log_prob(actions)


class MixtureActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` with a :class:`GaussianMixtureDistribution` action head.

    The components' initial means are spread evenly over [−0.5, 0.5] in every action dimension: with SB3's
    small orthogonal init of the action net they would otherwise start identical, receive identical gradients
    and never separate.

    Args:
        n_components: number of mixture components K (at least 2).
        *args, **kwargs: as for ``ActorCriticPolicy``.
    """

    def __init__(self, *args: Any, n_components: int = 2, **kwargs: Any) -> None:
        self.n_components = int(n_components)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        self.action_dist = GaussianMixtureDistribution(get_action_dim(self.action_space), self.n_components)
        super()._build(lr_schedule)
        k, d = self.n_components, get_action_dim(self.action_space)
        spread = th.linspace(-0.5, 0.5, k)
        net = self.action_net
        assert isinstance(net, nn.Linear)
        with th.no_grad():
            net.bias[k:] += spread.repeat_interleave(d)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["n_components"] = self.n_components
        return data


def is_mixture(policy: Any) -> bool:
    """True if ``policy`` has the Gaussian-mixture action head."""
    return isinstance(getattr(policy, "action_dist", None), GaussianMixtureDistribution)


def kl_estimate(reference: Any, current: Any, obs: th.Tensor) -> th.Tensor:
    """KL(π_reference ‖ π_current) averaged over ``obs``: exact for Gaussian heads, sampled for mixtures.

    For a mixture it is the one-sample estimate log π_ref(a) − log π_cur(a) with a ~ π_ref per observation,
    which is unbiased and differentiable in the current policy's parameters.
    """
    with th.no_grad():
        ref = reference.get_distribution(obs)
    cur = current.get_distribution(obs)
    if isinstance(ref, GaussianMixtureDistribution) or isinstance(cur, GaussianMixtureDistribution):
        with th.no_grad():
            actions = ref.sample()
            ref_logp = ref.log_prob(actions)
        return (ref_logp - cur.log_prob(actions)).mean()
    return th.distributions.kl_divergence(ref.distribution, cur.distribution).sum(-1).mean()


def component_weights(policy: Any, obs: np.ndarray) -> np.ndarray:
    """The mixture weights (n, K) that a mixture ``policy`` gives the observations ``obs``."""
    with th.no_grad():
        dist = policy.get_distribution(th.as_tensor(obs, dtype=th.float32))
    if not isinstance(dist, GaussianMixtureDistribution):
        raise TypeError("the policy has no mixture head")
    return dist._mixture().mixture_distribution.probs.numpy()


def mixture_mode(params: th.Tensor, components: int, action_dim: int) -> th.Tensor:
    """The mean of the most probable component, from a mixture head's raw output ``params`` (``(..., components +
    components · action_dim)``: the logits, then the means): the deterministic action, as the evaluator's exact pass
    and a frozen base compute it (the logits normalised as :class:`~torch.distributions.Categorical` does)."""
    logits = params[..., :components]
    logits = logits - logits.logsumexp(-1, keepdim=True)
    means = params[..., components:].reshape(*params.shape[:-1], components, action_dim)
    best = logits.argmax(-1)
    return means.gather(-2, best[..., None, None].expand(*best.shape, 1, action_dim)).squeeze(-2)


__all__ = [
    "GaussianMixtureDistribution",
    "MixtureActorCriticPolicy",
    "component_weights",
    "is_mixture",
    "kl_estimate",
    "mixture_mode",
]
