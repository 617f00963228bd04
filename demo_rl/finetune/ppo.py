"""PPO with the additions that fine-tuning a pretrained policy needs.

:class:`DemoPPO` is SB3's PPO whose ``train()`` adds, per minibatch:

* **critic warm-up** — for the first ``warmup_rollouts`` rollouts only the value loss is optimised and the
  actor (policy network, action head, log std) is left exactly unchanged, so that the value function catches up
  with a cloned actor before the actor's gradients depend on it (the collapse of ML-Agents #1032 / SB3 #543);
* an optional **BC regulariser** — the demonstrations' negative log-likelihood, weighted by a strength that
  fades linearly to zero over a number of env steps (ML-Agents' ``behavioral_cloning``);
* or a **KL pull** toward the pretrained policy: KL(π_pretrained ‖ π) on the rollout's observations, same fade
  (sampled for a mixture head, :func:`demo_rl.policies.mixture.kl_estimate`).

Its ``collect_rollouts()`` is SB3's loop with a lean inference path for the Gaussian head: the same tensor
operations in the same order as SB3's policy forward and ``torch.distributions.Normal`` (so the same actions,
values and log-probabilities bit for bit, and the same draws from torch's generator), without building the
distribution objects and their argument checks at every step. Everything else is SB3's PPO unchanged, so
checkpoints load with ``PPO.load``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


class DemoPPO(PPO):
    """PPO with critic warm-up and a fading BC or KL regulariser (see the module docstring)."""

    def __init__(
        self,
        *args: Any,
        warmup_rollouts: int = 0,
        regulariser: str = "none",
        reg_strength: float = 0.0,
        reg_fade_steps: int = 1,
        reg_batch_size: int = 512,
        demo_obs: np.ndarray | None = None,
        demo_acts: np.ndarray | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.warmup_rollouts = int(warmup_rollouts)
        self.regulariser = regulariser
        self.reg_strength = float(reg_strength)
        self.reg_fade_steps = int(reg_fade_steps)
        self.reg_batch_size = int(reg_batch_size)
        self._demo_obs = None if demo_obs is None else th.as_tensor(demo_obs, dtype=th.float32)
        self._demo_acts = None if demo_acts is None else th.as_tensor(demo_acts, dtype=th.float32)
        self._reference_policy: Any = None
        self._rollouts_trained = 0
        self._reg_gen = th.Generator().manual_seed(int(self.seed or 0))
        if regulariser == "kl":
            self.snapshot_reference_policy()

    def snapshot_reference_policy(self) -> None:
        """Freeze a copy of the current policy: the KL regulariser's reference, and the start policy that
        ``diag/kl_to_start`` measures from (:mod:`demo_rl.finetune.diagnostics`)."""
        import copy

        self._reference_policy = copy.deepcopy(self.policy)
        for p in self._reference_policy.parameters():
            p.requires_grad_(False)

    def regulariser_weight(self) -> float:
        """Current weight of the BC/KL term (fades linearly with env steps; ``reg_fade_steps`` 0: never)."""
        from demo_rl.finetune.config import fade_weight

        if self.regulariser == "none" or self.reg_strength <= 0:
            return 0.0
        return self.reg_strength * fade_weight(self.reg_fade_steps, self.num_timesteps)

    def in_warmup(self) -> bool:
        """True while the actor is frozen."""
        return self._rollouts_trained < self.warmup_rollouts

    def _actor_parameters(self) -> list[th.nn.Parameter]:
        pol = self.policy
        params = list(pol.action_net.parameters()) + list(pol.mlp_extractor.policy_net.parameters())
        if hasattr(pol, "log_std"):
            params.append(pol.log_std)
        if not pol.share_features_extractor:
            params += list(pol.pi_features_extractor.parameters())
        return params

    def _lean_inference(self) -> bool:
        """Whether :meth:`_act` may stand in for SB3's policy forward: a diagonal Gaussian head on flat Box
        observations and actions, SB3's own forward, no gSDE, no squashing (demo-rl's Gaussian policies; the mixture
        head takes SB3's path)."""
        pol = self.policy
        extractors = [pol.pi_features_extractor, pol.vf_features_extractor]
        cls = type(pol)
        return (
            type(pol.action_dist) is DiagGaussianDistribution
            and cls.forward is ActorCriticPolicy.forward
            and cls._get_action_dist_from_latent is ActorCriticPolicy._get_action_dist_from_latent
            and not self.use_sde
            and not pol.squash_output
            and isinstance(self.action_space, spaces.Box)
            and isinstance(self.observation_space, spaces.Box)
            and all(type(e) is FlattenExtractor for e in extractors)
        )

    def _act(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Sampled actions, values and log-probabilities of ``obs``: SB3's ``ActorCriticPolicy.forward`` and
        ``Normal(mean, ones_like(mean) * exp(log_std))``'s ``sample`` and ``log_prob``, operation by operation."""
        pol = self.policy
        features = obs.float()
        latent_pi = pol.mlp_extractor.policy_net(pol.pi_features_extractor(features))
        latent_vf = pol.mlp_extractor.value_net(pol.vf_features_extractor(features))
        values = pol.value_net(latent_vf)
        mean = pol.action_net(latent_pi)
        std = th.ones_like(mean) * pol.log_std.exp()
        actions = th.normal(mean, std)
        log_prob = (-((actions - mean) ** 2) / (2 * std**2) - std.log() - _LOG_SQRT_2PI).sum(dim=1)
        return actions, values, log_prob

    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
    ) -> bool:
        """SB3's ``OnPolicyAlgorithm.collect_rollouts`` with :meth:`_act` as the policy step (same data, bit for
        bit; SB3's own loop when :meth:`_lean_inference` says no)."""
        if not self._lean_inference():
            return bool(super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps))
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        low, high = self.action_space.low, self.action_space.high  # type: ignore[attr-defined]
        while n_steps < n_rollout_steps:
            with th.no_grad():
                actions_t, values, log_probs = self._act(th.as_tensor(self._last_obs))
            actions = actions_t.numpy()
            clipped_actions = np.clip(actions, low, high)
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos)
            n_steps += 1
            for idx in np.flatnonzero(dones):  # bootstrap a time-limit truncation (SB3 #633), one env at a time
                info = infos[idx]
                if info.get("terminal_observation") is not None and info.get("TimeLimit.truncated", False):
                    terminal_obs = self.policy.obs_to_tensor(info["terminal_observation"])[0]
                    with th.no_grad():
                        terminal_value = self.policy.predict_values(terminal_obs)[0]
                    rewards[idx] += self.gamma * terminal_value
            rollout_buffer.add(self._last_obs, actions, rewards, self._last_episode_starts, values, log_probs)  # type: ignore[arg-type]
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones
        with th.no_grad():
            values = self.policy.predict_values(th.as_tensor(new_obs))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def train(self) -> None:
        """One PPO update over the rollout buffer (SB3's, plus warm-up and regulariser)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        warmup = self.in_warmup()
        actor_params = self._actor_parameters()
        if warmup:
            for p in actor_params:
                p.requires_grad_(False)
        reg_w = 0.0 if warmup else self.regulariser_weight()
        entropy_losses, pg_losses, value_losses, clip_fractions, reg_losses = [], [], [], [], []
        approx_kl_divs: list[float] = []
        continue_training = True
        loss = th.zeros(())
        for _epoch in range(self.n_epochs):
            approx_kl_divs = []
            for rollout_data in self.rollout_buffer.get(self.batch_size):
                actions = rollout_data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = rollout_data.actions.long().flatten()
                if warmup:
                    values = self.policy.predict_values(rollout_data.observations).flatten()
                else:
                    values, log_prob, entropy = self.policy.evaluate_actions(rollout_data.observations, actions)
                    values = values.flatten()
                if clip_range_vf is None:
                    values_pred = values
                else:
                    values_pred = rollout_data.old_values + th.clamp(
                        values - rollout_data.old_values, -clip_range_vf, clip_range_vf
                    )
                value_loss = F.mse_loss(rollout_data.returns, values_pred)
                value_losses.append(value_loss.item())
                if warmup:
                    loss = self.vf_coef * value_loss
                else:
                    advantages = rollout_data.advantages
                    if self.normalize_advantage and len(advantages) > 1:
                        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                    ratio = th.exp(log_prob - rollout_data.old_log_prob)
                    policy_loss_1 = advantages * ratio
                    policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                    policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
                    pg_losses.append(policy_loss.item())
                    clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())
                    entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                    entropy_losses.append(entropy_loss.item())
                    loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                    if reg_w > 0.0:
                        reg = self._regulariser_loss(rollout_data.observations)
                        reg_losses.append(reg.item())
                        loss = loss + reg_w * reg
                    with th.no_grad():
                        log_ratio = log_prob - rollout_data.old_log_prob
                        approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                        approx_kl_divs.append(float(approx_kl_div))
                    if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                        continue_training = False
                        break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += 1
            if not continue_training:
                break
        if warmup:
            for p in actor_params:
                p.requires_grad_(True)
        self._rollouts_trained += 1
        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        log = self.logger.record
        if entropy_losses:
            log("train/entropy_loss", np.mean(entropy_losses))
            log("train/policy_gradient_loss", np.mean(pg_losses))
            log("train/approx_kl", np.mean(approx_kl_divs) if approx_kl_divs else 0.0)
            log("train/clip_fraction", np.mean(clip_fractions))
        log("train/value_loss", np.mean(value_losses))
        log("train/loss", loss.item())
        log("train/explained_variance", explained_var)
        log("train/critic_warmup", float(warmup))
        log("train/regulariser_weight", reg_w)
        if reg_losses:
            log("train/regulariser_loss", np.mean(reg_losses))
        if hasattr(self.policy, "log_std"):
            log("train/std", th.exp(self.policy.log_std).mean().item())
        log("train/n_updates", self._n_updates, exclude="tensorboard")
        log("train/clip_range", clip_range)

    def _regulariser_loss(self, obs: th.Tensor) -> th.Tensor:
        if self.regulariser == "bc":
            if self._demo_obs is None or self._demo_acts is None:
                raise RuntimeError("the BC regulariser needs demo_obs and demo_acts")
            idx = th.randint(0, len(self._demo_obs), (self.reg_batch_size,), generator=self._reg_gen)
            _, log_prob, _ = self.policy.evaluate_actions(self._demo_obs[idx], self._demo_acts[idx])
            return -log_prob.mean()
        if self.regulariser == "kl":
            from demo_rl.policies.mixture import kl_estimate

            return kl_estimate(self._reference_policy, self.policy, obs)
        return th.zeros(())

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_demo_obs", "_demo_acts", "_reference_policy", "_reg_gen"]
