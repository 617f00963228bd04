"""Rollouts for evaluation: re-exported from :mod:`demo_rl.envs.rollout`, the one rollout loop of demo-rl."""

from demo_rl.agents.base import Agent
from demo_rl.envs.rollout import VIDEO_EVERY, Rollout, drive_signal, run_episode

__all__ = ["VIDEO_EVERY", "Agent", "Rollout", "drive_signal", "run_episode"]
