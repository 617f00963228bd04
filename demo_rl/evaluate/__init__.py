"""Evaluation: rollouts of agents on named and random maps, completion-time records, tables, plots and videos.

``evaluate(EvaluationConfig(...))`` runs the episodes (:mod:`demo_rl.evaluate.evaluation`); agents come from
``load_agent`` (:mod:`demo_rl.agents`); each episode becomes an
:class:`~demo_rl.evaluate.records.EpisodeRecord` with its lower bound (:mod:`demo_rl.planning.lower_bound`).
"""

from __future__ import annotations

from demo_rl.evaluate.evaluation import (
    EVAL_SEED_OFFSET,
    EvaluationConfig,
    EvaluationResult,
    evaluate,
    random_map_seed,
)
from demo_rl.evaluate.records import EpisodeRecord, Summary, summaries_by_map, summaries_of_random, write_json
from demo_rl.evaluate.rollout import Rollout, run_episode
from demo_rl.evaluate.table import format_table

__all__ = [
    "EVAL_SEED_OFFSET",
    "EpisodeRecord",
    "EvaluationConfig",
    "EvaluationResult",
    "Rollout",
    "Summary",
    "evaluate",
    "format_table",
    "random_map_seed",
    "run_episode",
    "summaries_by_map",
    "summaries_of_random",
    "write_json",
]
