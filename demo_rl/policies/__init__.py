"""Policies: the one PPO constructor, the mixture action head, ensembles, residual corrections, the model card
stored in every model zip and the one loader that reads it (:mod:`~demo_rl.policies.loader`).

Modules: :mod:`~demo_rl.policies.ppo` (``PPOConfig``, ``make_ppo``), :mod:`~demo_rl.policies.mixture`,
:mod:`~demo_rl.policies.ensemble`, :mod:`~demo_rl.policies.residual`, :mod:`~demo_rl.policies.card` and
:mod:`~demo_rl.policies.loader`. Stable-Baselines3 and torch are imported only by the modules that need them.
"""
