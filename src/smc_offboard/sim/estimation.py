"""Euler-rate estimate from successive attitude samples (backward difference).

MAVLink telemetry carries body rates, from which Psi' = W omega can be rebuilt; that misses a
disturbance entering the kinematics (23)-(24) directly (the paper's mismatched d4). A backward
difference of the attitude itself sees it, at the cost of half a sample of delay. The in-process
simulator and the offboard process use this same estimator, so their results can be compared.
"""

from __future__ import annotations

from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.types import Vec3


class EulerRateDifferentiator:
    """(phi, theta, psi) samples -> (phi', theta', psi') by backward difference."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._e: Vec3 = (0.0, 0.0, 0.0)

    def update(self, t: float, euler: Vec3) -> Vec3 | None:
        """The rate over the last interval; None for the first sample or a non-increasing t."""
        prev_t, prev = self._t, self._e
        self._t, self._e = t, euler
        if prev_t is None or not t > prev_t:
            return None
        dt = t - prev_t
        return ((euler[0] - prev[0]) / dt, (euler[1] - prev[1]) / dt,
                wrap_pi(euler[2] - prev[2]) / dt)
