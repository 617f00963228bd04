"""Fixtures of the fault and fuzz tests."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from tests.reliability.fuzz_worker import Worker
from tests.reliability.helpers import REPO, cli_env


@pytest.fixture(scope="module")
def worker() -> Iterator[Worker]:
    """One fuzz worker per test module (restarted after a crash or a hang)."""
    w = Worker(REPO, cli_env(), timeout=float(os.environ.get("DEMO_RL_FUZZ_TIMEOUT", "60")))
    yield w
    w.close()
