"""Rollouts for evaluation: re-exported from :mod:`demo_rl.envs.rollout` and the batched evaluator
(:mod:`demo_rl.agents.evaluator`), where every episode of demo-rl runs."""

from demo_rl.agents.base import Agent
from demo_rl.agents.evaluator import run_episode
from demo_rl.envs.rollout import VIDEO_EVERY, Rollout, drive_signal

__all__ = ["VIDEO_EVERY", "Agent", "Rollout", "drive_signal", "run_episode"]
