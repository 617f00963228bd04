"""Residual RL over the frozen start policy: the clone's action plus a bounded, zero-initialised correction.

Fine-tuning a clone with PPO can unlearn it (the DAgger clones fell from 0.97 to 0.81 held-out success on the
drone, issue 33). With ``FinetuneConfig.residual.base = "init"`` (``finetune --init``), the policy trained is a
:class:`ResidualOverBasePolicy` whose Gaussian mean is

    ``base(obs) + scale · tanh(correction(obs))``

* ``base`` is a copy of the ``--init`` policy's actor (its MLP and action head; a mixture head gives its
  deterministic action, the mean of its most probable component), held as buffers, not parameters: no gradient,
  no optimiser, no warm-up toggling reaches it, and its weights stay bitwise those of the clone;
* ``correction`` is a fresh MLP of ``ppo.net_arch`` whose output layer starts at zero, so at step 0 the mean is
  exactly the clone's deterministic action (the evaluator's records equal the clone's), and the correction stays
  within ±``scale`` however far PPO pushes it;
* the std (state-independent, as SB3's) is the clone's (the geometric mean of a mixture's components) or
  ``init_std``; the critic is the clone's when its shapes fit (what a plain ``--init`` run starts from), else
  fresh; the critic warm-up (``warmup.rollouts``) trains it before the correction moves.

The base lives inside the model: no env wrapper, the observation is the env's, and the model zip is
self-contained (its card's ``base_policy`` gives the base's architecture, ``policy.pth`` holds both parts;
:mod:`demo_rl.policies.loader` builds and checks them without unpickling). Related work: ResiP (Ankile et al.
2024), Policy Decorator (Yuan et al. 2024); over the heuristic driver: :mod:`demo_rl.policies.residual`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import get_action_dim
from torch import nn
from torch.nn import functional as F

from demo_rl.errors import ModelError
from demo_rl.policies.mixture import mixture_mode


def base_layer_sizes(n_obs: int, n_act: int, net_arch: Sequence[int], components: int) -> list[int]:
    """The widths of the frozen actor's layers, input first: the MLP's, then the action head's output (the mean, or
    a mixture's ``components`` logits and means)."""
    out = components * (n_act + 1) if components else n_act
    return [n_obs, *net_arch, out]


class FrozenActor(nn.Module):
    """The deterministic action of a copied actor: ``Linear`` layers with ReLU/Tanh between them and a Gaussian
    (the mean) or mixture head (its most probable component's mean, as the evaluator computes it). The weights are
    buffers (``weight_<i>``, ``bias_<i>``): in the ``state_dict``, never trained.

    Args:
        n_obs: observation size.
        n_act: action size.
        net_arch: the hidden layers' widths.
        activation: ``relu`` or ``tanh``.
        components: mixture components (0: a Gaussian head).
    """

    def __init__(self, n_obs: int, n_act: int, net_arch: Sequence[int], activation: str, components: int) -> None:
        super().__init__()
        if activation not in ("relu", "tanh"):
            raise ValueError(f"activation must be relu or tanh, got {activation!r}")
        self.n_act, self.components, self.activation = n_act, int(components), activation
        sizes = base_layer_sizes(n_obs, n_act, net_arch, self.components)
        self.n_layers = len(sizes) - 1
        for i in range(self.n_layers):
            self.register_buffer(f"weight_{i}", th.zeros(sizes[i + 1], sizes[i]))
            self.register_buffer(f"bias_{i}", th.zeros(sizes[i + 1]))

    def layers(self) -> list[tuple[th.Tensor, th.Tensor]]:
        """The (weight, bias) of every layer, input first."""
        return [(getattr(self, f"weight_{i}"), getattr(self, f"bias_{i}")) for i in range(self.n_layers)]

    def forward(self, x: th.Tensor) -> th.Tensor:
        """The deterministic actions at observations ``x``."""
        act = th.relu if self.activation == "relu" else th.tanh
        for i, (weight, bias) in enumerate(self.layers()):
            x = F.linear(x, weight, bias)
            if i < self.n_layers - 1:
                x = act(x)
        if not self.components:
            return x
        return mixture_mode(x, self.components, self.n_act)

    def copy_from(self, policy: Any, where: str) -> None:
        """Copy the actor of a plain SB3 actor-critic ``policy`` (its MLP's ``Linear`` layers and its action net).

        Raises:
            ModelError: a layer whose shape is not this actor's.
        """
        linears = [m for m in policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)] + [policy.action_net]
        mine = self.layers()
        if len(linears) != len(mine):
            raise ModelError(f"{where}: the start policy has {len(linears)} layers, its card {len(mine)}")
        with th.no_grad():
            for i, (src, (weight, bias)) in enumerate(zip(linears, mine, strict=True)):
                if src.weight.shape != weight.shape or src.bias is None or src.bias.shape != bias.shape:
                    raise ModelError(f"{where}: layer {i} of the start policy is {list(src.weight.shape)}")
                weight.copy_(src.weight)
                bias.copy_(src.bias)


class ResidualLatent(nn.Module):
    """The actor's latent: the correction MLP's output followed by the frozen base action (so that SB3's forward,
    ``evaluate_actions`` and ``get_distribution`` pass both to the action net unchanged)."""

    def __init__(self, actor: nn.Module, base: FrozenActor) -> None:
        super().__init__()
        self.actor, self.base = actor, base

    def forward(self, features: th.Tensor) -> th.Tensor:
        return th.cat([self.actor(features), self.base(features)], dim=-1)


class ResidualHead(nn.Module):
    """The Gaussian mean from :class:`ResidualLatent`'s output: ``base + scale · tanh(linear(latent))``."""

    def __init__(self, linear: nn.Linear, scale: float) -> None:
        super().__init__()
        self.linear, self.scale = linear, float(scale)
        self.n_act = int(linear.out_features)

    def forward(self, latent: th.Tensor) -> th.Tensor:
        d = self.n_act
        return latent[..., -d:] + self.scale * th.tanh(self.linear(latent[..., :-d]))


class ResidualOverBasePolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` whose Gaussian mean is a frozen base actor's action plus a bounded correction (module
    docstring). The correction's output layer starts at zero. Built by :func:`~demo_rl.policies.ppo.make_ppo`
    from a :class:`~demo_rl.policies.ppo.FrozenBase` (:func:`~demo_rl.policies.ppo.frozen_base_of` reads it back).

    Args:
        base_net_arch: the base actor's hidden layers.
        base_activation: its activation.
        base_components: its mixture components (0: a Gaussian head).
        residual_scale: the correction's bound.
        *args, **kwargs: as for ``ActorCriticPolicy``.
    """

    def __init__(
        self,
        *args: Any,
        base_net_arch: Sequence[int] = (),
        base_activation: str = "tanh",
        base_components: int = 0,
        residual_scale: float = 0.5,
        **kwargs: Any,
    ) -> None:
        self.base_net_arch = tuple(int(w) for w in base_net_arch)
        self.base_activation = str(base_activation)
        self.base_components = int(base_components)
        self.residual_scale = float(residual_scale)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        d = get_action_dim(self.action_space)
        base = FrozenActor(self.features_dim, d, self.base_net_arch, self.base_activation, self.base_components)
        self.mlp_extractor.policy_net = ResidualLatent(self.mlp_extractor.policy_net, base)  # type: ignore[assignment]
        head = self.action_net
        assert isinstance(head, nn.Linear)
        with th.no_grad():
            head.weight.zero_()
            head.bias.zero_()
        self.action_net = ResidualHead(head, self.residual_scale)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    @property
    def base(self) -> FrozenActor:
        """The frozen base actor."""
        latent = self.mlp_extractor.policy_net
        assert isinstance(latent, ResidualLatent)
        return latent.base

    def base_actions(self, obs: th.Tensor) -> th.Tensor:
        """The base's deterministic actions at observations ``obs`` (for checks and diagnostics)."""
        with th.no_grad():
            return self.base(self.extract_features(obs, self.pi_features_extractor))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            base_net_arch=list(self.base_net_arch),
            base_activation=self.base_activation,
            base_components=self.base_components,
            residual_scale=self.residual_scale,
        )
        return data


def is_residual_over_base(policy: Any) -> bool:
    """Whether ``policy`` is a :class:`ResidualOverBasePolicy`."""
    return isinstance(policy, ResidualOverBasePolicy)


def start_from(policy: ResidualOverBasePolicy, source: Any, where: str) -> bool:
    """Set a fresh residual ``policy`` to start from the plain SB3 actor-critic ``source`` (the ``--init``
    policy): its actor into the frozen base, its std (a mixture's: the geometric mean of its components'), and its
    critic when the shapes fit. Returns whether the critic was copied.

    Raises:
        ModelError: the source's actor does not fit the base (the caller checked the card first).
    """
    policy.base.copy_from(source, where)
    with th.no_grad():
        theirs = source.log_std.detach()
        policy.log_std.copy_(theirs.mean(0) if theirs.dim() == 2 else theirs)
    mine = {k: v for k, v in policy.state_dict().items() if k.startswith(("mlp_extractor.value_net.", "value_net."))}
    theirs_sd = source.state_dict()
    if not all(k in theirs_sd and theirs_sd[k].shape == v.shape for k, v in mine.items()):
        return False
    with th.no_grad():
        for k, v in mine.items():
            v.copy_(theirs_sd[k])
    return True


__all__ = [
    "FrozenActor",
    "ResidualHead",
    "ResidualLatent",
    "ResidualOverBasePolicy",
    "base_layer_sizes",
    "is_residual_over_base",
    "start_from",
]
