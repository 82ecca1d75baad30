"""The ArduCopter personality against the real ArduCopter SITL (issue 21): the flights and
checks of ``test_personality_fidelity.py`` (see its docstring; the flights:
``personality_flights``), in a file of their own so that a parallel run flies them beside PX4's.
"""

from __future__ import annotations

import pytest
from personality_flights import (
    Flight,
    check_flies_as_the_real_autopilot_did,
    check_sosmc_hw_beats_position_control,
    fly_all,
)

pytestmark = [pytest.mark.loopback, pytest.mark.slow]


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> dict[Flight, dict[str, float]]:
    """ArduCopter's flights (``personality_flights.flights``)."""
    return fly_all(tmp_path_factory.mktemp("fidelity"), "ardupilot")


def test_the_personality_flies_as_the_real_autopilot_did(flown):
    check_flies_as_the_real_autopilot_did("ardupilot", flown)


@pytest.mark.parametrize("scenario,ratio", [("viviani", 0.5), ("s1", 1.0)])
def test_sosmc_hw_beats_the_autopilots_own_position_control(scenario, ratio, flown):
    check_sosmc_hw_beats_position_control("ardupilot", scenario, ratio, flown)
