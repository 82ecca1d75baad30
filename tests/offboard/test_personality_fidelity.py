"""The built-in personalities against the real autopilots (issue 21).

The real PX4 1.15 SIH and ArduCopter SITL flights of 2026-12-24 (``../shared/data/logs``,
section 6, and the issue's table for the flights not in the logs), flown again on the
personalities with the vehicles that carry the simulators' drag and the law as it was flown
there (``sosmc_hw`` without H13b / H15b), scored as the offboard scores a real autopilot: the
estimate it receives against the reference (``telemetry_rmse``). Each axis must be within 1.5x
of the real autopilot's (or within 10 mm where both are under 20 mm), the issue's criterion.
ArduCopter's rows fly ``ardupilot-sitl``; PX4's replay a recorded EKF2 error
(``px4-sih-replay-*``: the row's own flight's ULog where the shared logs hold it, else the same
path's; PX4's position control in s1, with neither, the median over all three), since one draw
of the random ``px4-sih`` spreads wider than 1.5x over seeds (docs/results.md, "The
personalities against the real autopilots").

Then the law as shipped on the fitted random conditions (``px4-sih`` / ``ardupilot-sitl``,
the world campaigns fly): on the Viviani path its max-axis RMSE at most 0.5x the autopilot's
own position control's and at most 0.1 m; in s1 at most 1x.

This file: the issue's table against the shared logs, and PX4's flights;
``test_personality_fidelity_ardupilot.py``: ArduCopter's (the flights: ``personality_flights``).
"""

from __future__ import annotations

import pytest
from personality_flights import (
    REAL,
    TLOGS,
    Flight,
    check_flies_as_the_real_autopilot_did,
    check_sosmc_hw_beats_position_control,
    fly_all,
    real,
)

pytestmark = [pytest.mark.loopback, pytest.mark.slow]


@pytest.mark.parametrize("key", sorted(TLOGS), ids="-".join)
def test_the_issues_table_is_the_shared_logs_within_their_rerun(key):
    """The issue's figures are flights of the same day as the logs': each axis within 10 %."""
    assert real(key) == pytest.approx(REAL[key], rel=0.1, abs=0.003)


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> dict[Flight, dict[str, float]]:
    """PX4's flights (``personality_flights.flights``)."""
    return fly_all(tmp_path_factory.mktemp("fidelity"), "px4")


def test_the_personality_flies_as_the_real_autopilot_did(flown):
    check_flies_as_the_real_autopilot_did("px4", flown)


@pytest.mark.parametrize("scenario,ratio", [("viviani", 0.5), ("s1", 1.0)])
def test_sosmc_hw_beats_the_autopilots_own_position_control(scenario, ratio, flown):
    check_sosmc_hw_beats_position_control("px4", scenario, ratio, flown)
