"""TruthTracker.at: the true state at a telemetry time, exact, interpolated or nearest (its
fast path for the newest sample gives what the search does)."""

from __future__ import annotations

import pytest

from smc_offboard.core.types import VehicleState
from smc_offboard.offboard.telemetry import TruthTracker


def _state(t: float, x: float) -> VehicleState:
    return VehicleState(t, (x, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.1), (0.0, 0.0, 0.0))


@pytest.fixture
def truth() -> TruthTracker:
    tr = TruthTracker()
    for t, x in ((0.0, 0.0), (0.004, 1.0), (0.008, 3.0)):
        tr.add(_state(t, x))
    return tr


@pytest.mark.parametrize(("t", "x"), [(0.008, 3.0), (0.008 + 5e-7, 3.0), (0.008 - 5e-7, 3.0),
                                      (0.004, 1.0), (0.0, 0.0), (0.006, 2.0), (0.002, 0.5)])
def test_exact_within_a_microsecond_or_interpolated(truth, t, x):
    """GIVEN true states at 0, 4 and 8 ms WHEN read at a sample's time (within 1 us) or
    between two THEN that sample, or the linear interpolation, stamped with the time asked."""
    s = truth.at(t, 0.006)
    assert s is not None
    assert s.t_s == t
    assert s.pos_enu_m == pytest.approx((x, 0.0, 1.0), abs=1e-12)


def test_after_the_newest_the_nearest_within_tolerance_else_none(truth):
    """GIVEN the newest true state at 8 ms WHEN read 0.5 ms after it THEN that state (within
    the tolerance), and None 12 ms after it."""
    s = truth.at(0.0085, 0.006)
    assert s is not None and s.t_s == 0.0085 and s.pos_enu_m[0] == 3.0
    assert truth.at(0.020, 0.006) is None


def test_a_single_sample():
    """GIVEN one true state WHEN read at its time THEN it comes back."""
    tr = TruthTracker()
    tr.add(_state(1.0, 7.0))
    s = tr.at(1.0, 0.006)
    assert s is not None and s.pos_enu_m[0] == 7.0
    assert tr.at(1.5, 0.006) is None
