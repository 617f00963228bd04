"""Agents that act for a batch of envs, and the exact forward pass of learnt models.

The batched evaluator (:mod:`demo_rl.agents.evaluator`) steps many envs side by side and asks a
:class:`BatchAgent` for the actions of every live episode at once. :func:`batched` turns any agent into one:

* a learnt model (``ModelAgent``, ``ResidualAgent``, an ensemble through them) offers ``batched()``: one
  forward pass for the whole batch (:class:`ModelBatch`, :class:`ResidualBatch`);
* anything else (the heuristic drivers, the human model, the reference tracker: they read the env's state) gets
  one copy per episode (:class:`PerEnvAgents`), each acting on its own env as it would alone.

The trap: torch's float32 CPU kernels round differently by batch size (``models/car.zip``'s actions for 257
observations as one batch and one by one differ by up to 1.4e-6), and the physics amplifies such a difference
over thousands of steps. :class:`ExactForward` therefore computes the actor in float64 and rounds the action to
float32: float64 results that differ by batch size differ by ~1e-16, far below float32's rounding step, so the
rounded actions are bitwise those of one observation at a time (checked over thousands of observations in
``tests/agents/test_batched.py``); :class:`LeanActor` runs the usual actors' layers as bare tensor operations,
the same kernels without the modules' per-call cost. ``ModelAgent`` uses the same pass for one observation, so
one-at-a-time and batched evaluation give the same records; against the float32 pass of earlier versions the
records moved by rounding only (the figures: docs/evaluation.md, "The batched evaluator").
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from demo_rl.agents.base import Agent
from demo_rl.envs.rollout import BatchAgent
from demo_rl.policies.residual import ResidualConfig, combine, driver_for


class ObsTransform(Protocol):
    """A per-episode observation transform (the standstill clock a model without it in its env needs)."""

    def reset(self, env: gym.Env[Any, Any]) -> None: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


def batched(agent: Any) -> BatchAgent:
    """``agent`` as a :class:`BatchAgent`: its own ``batched()`` if it has one (learnt models), else one copy of it
    per episode (:class:`PerEnvAgents`; pass a fresh agent, not one holding an env)."""
    make = getattr(agent, "batched", None)
    if callable(make):
        return make()
    template = copy.deepcopy(agent)
    return PerEnvAgents(lambda env: copy.deepcopy(template))


class PerEnvAgents:
    """One single-env agent per episode, built by ``factory(env)`` at the episode's reset; each acts on its env.

    Args:
        factory: a fresh agent for an env.
        torch_seeded: give every episode its own torch random stream seeded with its reset seed, as a loop that
            calls ``torch.manual_seed(seed)`` before each episode would (for agents that sample from torch).
    """

    def __init__(self, factory: Callable[[gym.Env[Any, Any]], Agent], *, torch_seeded: bool = False) -> None:
        self.factory = factory
        self.torch_seeded = torch_seeded
        self._agents: dict[int, Agent] = {}
        self._rng_states: dict[int, Any] = {}

    def reset(self, slot: int, env: gym.Env[Any, Any], seed: int) -> None:
        """Build and reset the episode's agent."""
        agent = self.factory(env)
        agent.reset(env)
        self._agents[slot] = agent
        if self.torch_seeded:
            import torch as th

            with th.random.fork_rng(devices=[]):
                th.manual_seed(seed)
                self._rng_states[slot] = th.get_rng_state()

    def act(
        self, slots: Sequence[int], obs: Sequence[np.ndarray], envs: Sequence[gym.Env[Any, Any]]
    ) -> list[np.ndarray]:
        """Each episode's agent acts on its own env."""
        if not self.torch_seeded:
            return [self._agents[s].act(o, e) for s, o, e in zip(slots, obs, envs, strict=True)]
        import torch as th

        out = []
        with th.random.fork_rng(devices=[]):  # the caller's torch stream stays where it was
            for s, o, e in zip(slots, obs, envs, strict=True):
                th.set_rng_state(self._rng_states[s])
                out.append(self._agents[s].act(o, e))
                self._rng_states[s] = th.get_rng_state()
        return out


def _torch_policy(model: Any) -> Any:
    """The SB3 actor-critic behind ``model`` (the policy itself, a loaded policy, a PPO model), or None."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    for candidate in (model, getattr(model, "policy", None)):
        if isinstance(candidate, ActorCriticPolicy):
            return candidate
    return None


class _Actor:
    """A float64 copy of the actor of an SB3 policy: its features extractor, actor MLP, action net, log std and an
    action distribution of the same kind (copied module by module: a policy in training holds tensors that cannot
    be deep-copied)."""

    def __init__(self, policy: Any) -> None:
        self.features = copy.deepcopy(policy.pi_features_extractor).double().eval()
        self.mlp = copy.deepcopy(policy.mlp_extractor.policy_net).double().eval()
        self.action_net = copy.deepcopy(policy.action_net).double().eval()
        log_std = getattr(policy, "log_std", None)
        self.log_std = None if log_std is None else log_std.detach().clone().double()
        self.action_dist = copy.copy(policy.action_dist)
        self.action_dist.distribution = None

    def mean_actions(self, x: Any) -> Any:
        """The action net's output at float64 observations ``x``."""
        return self.action_net(self.mlp(self.features(x)))


class LeanActor:
    """The float64 actor of :class:`_Actor` without its modules' per-call cost: a flatten extractor, an MLP of
    ``Linear`` layers and ReLU/Tanh activations and a linear action net, run as the bare tensor operations
    ``nn.Linear`` runs (``addmm(bias, x, weight.t())``, the activation in place), and the deterministic action of a
    diagonal Gaussian (its mean) or of a Gaussian mixture (its most probable component's mean, as :func:`_mode`).

    The same kernels on the same float64 tensors as the modules, so the same actions (``tests/agents/
    test_batched.py`` checks it bitwise over thousands of observations and every batch size); a third to a half of
    the modules' cost per call at the batch sizes of an evaluation (docs/benchmarks.md). :meth:`build` gives None
    for anything else (another extractor, activation or distribution), which then runs through the modules.
    """

    def __init__(self, layers: list[tuple[Any, Any, str | None]], mixture: tuple[int, int] | None) -> None:
        from demo_rl.policies.mixture import mixture_mode

        self.layers = layers
        self.mixture = mixture
        self._mode = mixture_mode  # held here: this module imports torch lazily, and forward is the hot path

    @staticmethod
    def build(actor: _Actor) -> LeanActor | None:
        """The lean copy of ``actor``, or None if it holds a part this class does not compute."""
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.torch_layers import FlattenExtractor
        from torch import nn

        from demo_rl.policies.mixture import GaussianMixtureDistribution

        if type(actor.features) is not FlattenExtractor or not isinstance(actor.mlp, nn.Sequential):
            return None
        dist = actor.action_dist
        mixture: tuple[int, int] | None = None
        if type(dist) is GaussianMixtureDistribution:
            mixture = (dist.n_components, dist.action_dim)
        elif type(dist) is not DiagGaussianDistribution:
            return None
        layers: list[tuple[Any, Any, str | None]] = []
        for module in [*actor.mlp, actor.action_net]:
            if type(module) is nn.Linear and module.bias is not None:
                layers.append((module.weight.detach().t(), module.bias.detach(), None))
            elif type(module) in (nn.ReLU, nn.Tanh) and layers and layers[-1][2] is None:
                layers[-1] = (layers[-1][0], layers[-1][1], type(module).__name__)
            else:
                return None
        return LeanActor(layers, mixture)

    def __call__(self, x: Any) -> Any:
        """The deterministic actions at float64 observations ``x`` ``(n, obs_dim)`` (a float64 tensor)."""
        import torch as th

        for weight_t, bias, activation in self.layers:
            x = th.addmm(bias, x, weight_t)
            if activation == "ReLU":
                x.relu_()
            elif activation == "Tanh":
                x.tanh_()
        if self.mixture is None:
            return x
        return self._mode(x, *self.mixture)


class ExactForward:
    """The deterministic actions of ``model`` for a batch of observations, bitwise independent of the batch size.

    ``model``: a loaded policy, an SB3 actor-critic or PPO model, or an ensemble (``members``, the vote of
    :class:`~demo_rl.policies.ensemble.PolicyEnsemble`), copied in float64 when this is built (build a new one
    after the weights change). Anything else is asked one observation at a time through its ``predict``.
    """

    def __init__(self, model: Any) -> None:
        members = getattr(model, "members", None)
        sources = list(members) if members is not None else [model]
        policies = [_torch_policy(m) for m in sources]
        self.model = model
        self._policies = [_Actor(p) for p in policies] if all(p is not None for p in policies) else None
        self._ensemble = members is not None
        self._lean = LeanActor.build(self._policies[0]) if self._policies and not self._ensemble else None
        space = model.action_space
        self._low, self._high = space.low, space.high

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(n, action_dim)`` float32, clipped to the action space, for observations ``(n, obs_dim)``."""
        if self._policies is None:
            rows = [np.asarray(self.model.predict(o, deterministic=True)[0], dtype=np.float32) for o in obs]
            return np.stack([r.reshape(-1) for r in rows])
        import torch as th

        if self._lean is not None:
            x = np.asarray(obs, dtype=np.float32).reshape(len(obs), -1).astype(np.float64)
            with th.no_grad():
                lean = self._lean(th.from_numpy(x))
            return np.clip(lean.numpy().astype(np.float32), self._low, self._high)
        return np.clip(self.module_actions(obs), self._low, self._high)

    def module_actions(self, obs: np.ndarray) -> np.ndarray:
        """The unclipped float32 actions through the float64 modules (what :class:`LeanActor` computes faster)."""
        assert self._policies is not None
        import torch as th

        with th.no_grad():
            x = th.as_tensor(np.asarray(obs, dtype=np.float32)).to(th.float64)
            if not self._ensemble:
                action = _mode(self._policies[0], x)
            else:
                from demo_rl.policies.ensemble import _log_likelihoods

                dists = [_distribution(p, x) for p in self._policies]
                stacked = th.stack([d.get_actions(deterministic=True) for d in dists])  # (M, n, action_dim)
                score = sum(_log_likelihoods(d, stacked) for d in dists)
                assert isinstance(score, th.Tensor)
                best = score.argmax(0)
                action = stacked[best, th.arange(best.shape[0])]
        out: np.ndarray = action.numpy().astype(np.float32)
        return out


def _distribution(actor: _Actor, x: Any) -> Any:
    """The action distribution of ``actor`` at float64 observations ``x`` (SB3's ``get_distribution`` without its
    cast to float32)."""
    dist = copy.copy(actor.action_dist)
    return dist.proba_distribution(actor.mean_actions(x), actor.log_std)


def _mode(actor: _Actor, x: Any) -> Any:
    """The deterministic action of ``actor`` at float64 observations ``x``: the Gaussian's mean, the mixture's
    most probable component's mean (what the distributions' ``mode()`` computes, without building them)."""
    from stable_baselines3.common.distributions import DiagGaussianDistribution

    from demo_rl.policies.mixture import GaussianMixtureDistribution, mixture_mode

    dist = actor.action_dist
    if isinstance(dist, GaussianMixtureDistribution):
        return mixture_mode(actor.mean_actions(x), dist.n_components, dist.action_dim)
    if isinstance(dist, DiagGaussianDistribution):
        return actor.mean_actions(x)
    return _distribution(actor, x).get_actions(deterministic=True)


class _NoTransform:
    def reset(self, env: gym.Env[Any, Any]) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return obs


class ModelBatch:
    """A learnt model driving a batch: one :class:`ExactForward` pass per step for every live episode.

    Args:
        model: the model (see :class:`ExactForward`), copied when this is built.
        transform: a fresh per-episode observation transform (the standstill clock), or None.
    """

    def __init__(self, model: Any, transform: Callable[[], ObsTransform] | None = None) -> None:
        self.forward = ExactForward(model)
        self._make = transform or _NoTransform
        self._transforms: dict[int, ObsTransform] = {}

    def reset(self, slot: int, env: gym.Env[Any, Any], seed: int) -> None:
        """Restart the episode's observation transform."""
        t = self._make()
        t.reset(env)
        self._transforms[slot] = t

    def act(
        self, slots: Sequence[int], obs: Sequence[np.ndarray], envs: Sequence[gym.Env[Any, Any]]
    ) -> list[np.ndarray]:
        """One forward pass for the batch."""
        x = np.stack([self._transforms[s](np.asarray(o, dtype=np.float32)) for s, o in zip(slots, obs, strict=True)])
        return list(self.forward(x))


class ResidualBatch:
    """A residual model driving a batch: each episode's base driver acts on its env, then one forward pass
    corrects every base action (what ``ResidualAgent`` does for one env).

    Args:
        model: a model trained on ``ResidualWrapper`` envs.
        cfg: its residual setting.
        transform: a fresh per-episode observation transform (the clock, before the base action), or None.
    """

    def __init__(self, model: Any, cfg: ResidualConfig, transform: Callable[[], ObsTransform] | None = None) -> None:
        self.cfg = cfg
        self.forward = ExactForward(model)
        self._make = transform or _NoTransform
        self._drivers: dict[int, Agent] = {}
        self._transforms: dict[int, ObsTransform] = {}

    def reset(self, slot: int, env: gym.Env[Any, Any], seed: int) -> None:
        """Start the episode's driver and transform."""
        driver = driver_for(env, self.cfg.base)
        driver.reset(env)
        t = self._make()
        t.reset(env)
        self._drivers[slot], self._transforms[slot] = driver, t

    def act(
        self, slots: Sequence[int], obs: Sequence[np.ndarray], envs: Sequence[gym.Env[Any, Any]]
    ) -> list[np.ndarray]:
        """The base actions plus the model's corrections, one forward pass for the batch."""
        bases, rows = [], []
        for s, o, e in zip(slots, obs, envs, strict=True):
            base = np.asarray(self._drivers[s].act(o, e), dtype=np.float32).reshape(-1)
            bases.append(base)
            rows.append(np.concatenate([self._transforms[s](np.asarray(o, dtype=np.float32)), base]))
        residuals = self.forward(np.stack(rows))
        return [combine(b, r, self.cfg.scale) for b, r in zip(bases, residuals, strict=True)]
