"""Shared pieces of the fuzz tests: bounded hypothesis settings, the worker fixture, the case counter."""

from __future__ import annotations

import os
from typing import Any

from hypothesis import HealthCheck, Phase, settings

CLEAN = ("ok", "error")
"""Outcomes that pass: a result, or one clean error."""


def fuzz_settings(examples: int, *, slow: bool = False) -> Any:
    """Hypothesis settings bounded in examples (no deadline: each case has the worker's timeout instead), no
    example database (nothing written to the checkout), derandomised in the default run (the same cases every
    time, so the suite's figures are reproducible) and random in the slow one (new cases every run), and not
    shrunk (a hanging case would cost the worker's timeout per shrinking step; the failure names the case).
    ``DEMO_RL_FUZZ_EXAMPLES`` overrides the count."""
    n = int(os.environ.get("DEMO_RL_FUZZ_EXAMPLES", examples))
    return settings(
        max_examples=n,
        deadline=None,
        database=None,
        derandomize=not slow,
        phases=[Phase.explicit, Phase.reuse, Phase.generate],  # no shrinking: a hang costs a timeout per attempt
        report_multiple_bugs=False,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


def check_clean(answer: dict[str, Any], case: dict[str, Any], outcomes: dict[str, int]) -> None:
    """Count the answer's outcome and fail unless it is a result or one clean error."""
    outcomes[answer["outcome"]] = outcomes.get(answer["outcome"], 0) + 1
    assert answer["outcome"] in CLEAN, f"{case['kind']}: {answer}"
