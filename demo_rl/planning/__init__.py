"""Path planning: a reduced visibility graph over clearance-inflated obstacles, searched with A*."""

from demo_rl.planning.planner import Plan, plan_path

__all__ = ["Plan", "plan_path"]
