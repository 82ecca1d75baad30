"""Euler-rate estimate from successive attitude samples (backward difference).

MAVLink telemetry carries body rates, from which Psi' = W omega can be rebuilt; that misses a
disturbance entering the kinematics (23)-(24) directly (the paper's mismatched d4). A backward
difference of the attitude itself sees it, at the cost of half a sample of delay. The in-process
simulator and the offboard process use this same estimator, so their results can be compared.
"""

from __future__ import annotations

from typing import NamedTuple

from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.types import Vec3


class DifferenceState(NamedTuple):
    """The last sample :func:`difference_step` took (``started``: there is one)."""

    started: bool
    t: float
    e: Vec3


def difference_step(st: DifferenceState, t: float, euler: Vec3) -> tuple[
        bool, Vec3, DifferenceState]:
    """(there is a rate, the rate over the last interval, the next state): no rate for the
    first sample or a non-increasing t (pure, so that the compiled loop runs it)."""
    prev = st.e
    nxt = DifferenceState(True, t, euler)
    if not st.started or not t > st.t:
        return False, (0.0, 0.0, 0.0), nxt
    dt = t - st.t
    return True, ((euler[0] - prev[0]) / dt, (euler[1] - prev[1]) / dt,
                  wrap_pi(euler[2] - prev[2]) / dt), nxt


class EulerRateDifferentiator:
    """(phi, theta, psi) samples -> (phi', theta', psi') by backward difference
    (:func:`difference_step` on the state this object holds)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.state = DifferenceState(False, 0.0, (0.0, 0.0, 0.0))

    def update(self, t: float, euler: Vec3) -> Vec3 | None:
        """The rate over the last interval; None for the first sample or a non-increasing t."""
        ok, rates, self.state = difference_step(self.state, t, euler)
        return rates if ok else None
