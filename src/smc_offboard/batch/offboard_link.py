"""The links of an offboard law's control class (``sim.loop``'s ``_control_offboard``): each
sample's estimate sent over the telemetry link on its control steps, the law stepped on each
message that arrives (at the message's time, over the control periods since the last one),
its command sent over the setpoint link and held by the actuator as received."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.link import LinkArrays
from smc_offboard.batch.setup import SimSetup
from smc_offboard.conditions.schema import LinkConditions
from smc_offboard.core.types import Reference


def flat_reference(r: Reference) -> list[Any]:
    """The reference's 12 numbers (position, velocity, acceleration, yaw and its rates)."""
    return [*r.pos_enu_m, *r.vel_enu_m_s, *r.acc_enu_m_s2, r.yaw_rad, r.yaw_rate_rad_s,
            r.yaw_acc_rad_s2]


def reference_of(v: Arr) -> Reference:
    """The inverse of :func:`flat_reference` on (12, N): a Reference of arrays."""
    return Reference((v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]),  # type: ignore[arg-type]
                     v[9], v[10], v[11])  # type: ignore[arg-type]


@functools.lru_cache(maxsize=256)
def _flat_at(traj: Callable[[float], Reference], t: float) -> list[Any]:
    """:func:`flat_reference` of ``traj(t)`` (a message's time recurs over the rows until it
    arrives: remembered)."""
    return flat_reference(traj(t))


def reference_at(traj: Callable[[float], Reference], t: Arr) -> Reference:
    """The trajectory at each sample's time ``t`` (evaluated once per distinct time)."""
    times, inv = np.unique(t, return_inverse=True)
    table = np.array([_flat_at(traj, a) for a in times.tolist()], dtype=float)
    return reference_of(table[inv.reshape(-1)].T)


class OffboardLinks:
    """The telemetry link (estimates of ``size`` numbers), the setpoint link (commands), the
    command each sample's actuator holds and the time of each sample's last message."""

    def __init__(self, setups: Sequence[SimSetup], h: float, size: int, period: Arr,
                 hover: Arr) -> None:
        self.telemetry = LinkArrays(setups, "telemetry", size, h)
        self.setpoints = LinkArrays(setups, "setpoints", 4, h)
        self.period, self.hover = period, hover
        self.reset()

    @staticmethod
    def of(setups: Sequence[SimSetup], h: float, size: int, period: Arr,
           hover: Arr) -> OffboardLinks | None:
        """The class's links, or None when every sample's are instant."""
        if all(s.conditions.link == LinkConditions() for s in setups):
            return None
        return OffboardLinks(setups, h, size, period, hover)

    def reset(self) -> None:
        self.telemetry.reset()
        self.setpoints.reset()
        self.applied = self.hover.copy()  # (4, N): the command each actuator holds
        self.t_last = np.full(len(self.period), math.nan)

    def steps(self, recv: Arr, t_msg: Arr) -> Arr:
        """Control periods since each receiver's last message (1 at its first), as
        ``_PythonLoop._steps_since``: max(1, round((t - last) / period))."""
        last = self.t_last[recv]
        n = np.maximum(1.0, np.rint((t_msg - last) / self.period[recv]))
        self.t_last[recv] = t_msg
        return np.where(np.isnan(last), 1.0, n).astype(int)
