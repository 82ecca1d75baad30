"""Fixtures for the log tests: the two shared third-party tlogs, evaluated once."""

from __future__ import annotations

from pathlib import Path

import pytest
from smclog_helpers import ARDUPILOT_LOG, PX4_LOG, SHARED_LOGS

from smc_offboard.logs.evaluate import Evaluation, evaluate


@pytest.fixture(scope="session")
def shared_logs() -> Path:
    if not (SHARED_LOGS / PX4_LOG).is_file() or not (SHARED_LOGS / ARDUPILOT_LOG).is_file():
        pytest.fail(f"the shared tlogs are missing: expected {PX4_LOG} and {ARDUPILOT_LOG} in "
                    f"{SHARED_LOGS} (a copy of shared/ beside the repository)")
    return SHARED_LOGS


@pytest.fixture(scope="session")
def px4(shared_logs: Path) -> Evaluation:
    return evaluate(shared_logs / PX4_LOG)


@pytest.fixture(scope="session")
def ardupilot(shared_logs: Path) -> Evaluation:
    return evaluate(shared_logs / ARDUPILOT_LOG)
