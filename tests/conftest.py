"""Shared fixtures: the shipped parameter files, loaded once per session."""

from __future__ import annotations

import pytest

from smc_offboard import params


@pytest.fixture(scope="session")
def vehicle() -> params.VehicleParams:
    return params.load_vehicle()


@pytest.fixture(scope="session")
def position_loop() -> params.PositionLoopParams:
    return params.load_position_loop()


@pytest.fixture(scope="session")
def gains() -> dict[str, object]:
    return {name: params.load_gains(name) for name in params.GAINS_CLASSES}
