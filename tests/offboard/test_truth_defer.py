"""The simulator's truth made after the control step (``TruthTracker.defer``): the same
samples, in the same order, as when each is added on arrival."""

from __future__ import annotations

from smc_offboard.core.types import VehicleState
from smc_offboard.offboard.telemetry import TruthTracker


def _state(t: float) -> VehicleState:
    return VehicleState(t, (t, 2.0 * t, -t), (1.0, 0.0, 0.0), (0.0, 0.0, 0.1 * t),
                        (0.0, 0.0, 0.0))


#: arrival order: one out of order (ignored), one not usable (None)
ARRIVALS = [0.000, 0.004, 0.008, 0.006, None, 0.012, 0.016]


def test_deferred_samples_read_as_added_ones() -> None:
    """GIVEN the same arrivals added at once to one tracker and deferred on another WHEN read
    between and after them THEN the same states, counts and samples kept."""
    now, later = TruthTracker(keep_s=0.01), TruthTracker(keep_s=0.01)
    made: list[float] = []

    def maker(t: float | None) -> object:
        def make() -> VehicleState | None:
            made.append(-1.0 if t is None else t)
            return None if t is None else _state(t)
        return make

    for k, t in enumerate(ARRIVALS):
        if t is not None:
            now.add(_state(t))
        later.defer(maker(t))  # type: ignore[arg-type]
        if k == 3:
            assert later.at(0.005, 0.006) == now.at(0.005, 0.006)
    assert made == [0.0, 0.004, 0.008, 0.006]  # made when read, in arrival order
    later.settle()
    assert made[4:] == [-1.0, 0.012, 0.016]
    for t in (0.004, 0.0061, 0.014, 0.016, 0.03):
        assert later.at(t, 0.006) == now.at(t, 0.006)
    assert later.received == now.received == 5  # 0.006 came after 0.008: ignored
    assert list(later.samples) == list(now.samples)


def test_a_long_wait_does_not_pile_up_samples() -> None:
    """GIVEN more deferred samples than PENDING_MAX and no read WHEN deferred THEN they were
    made on the way (none held beyond the bound)."""
    tr = TruthTracker(keep_s=100.0)
    for k in range(TruthTracker.PENDING_MAX + 10):
        tr.defer(lambda k=k: _state(0.004 * k))  # type: ignore[misc]
    assert tr.received >= TruthTracker.PENDING_MAX
    assert len(tr._pending) < TruthTracker.PENDING_MAX
