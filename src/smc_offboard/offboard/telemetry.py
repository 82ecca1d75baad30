"""Vehicle state from telemetry, with freshness and message-loss accounting (no I/O).

Attitude comes from ATTITUDE or ATTITUDE_QUATERNION, position and velocity from
LOCAL_POSITION_NED, already converted to the paper's frames by :mod:`smc_offboard.link`.
A control step is due when both have been updated since the last step (so that in lockstep the
controller sees the state of one instant); a state older than ``stale_after_s`` of wall time, or
non-finite, never reaches the control law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from smc_offboard.types import Vec3, VehicleState


@dataclass
class LinkStats:
    """Counts per message type, and MAVLink sequence gaps of the autopilot's messages."""

    received: dict[str, int] = field(default_factory=dict)
    lost: int = 0
    rejected: int = 0  # non-finite or out-of-order telemetry
    _last_seq: int | None = None

    def count(self, msg_type: str) -> None:
        self.received[msg_type] = self.received.get(msg_type, 0) + 1

    def sequence(self, seq: int) -> None:
        if self._last_seq is not None:
            self.lost += (seq - self._last_seq - 1) % 256
        self._last_seq = seq

    @property
    def total(self) -> int:
        return sum(self.received.values())

    @property
    def loss_fraction(self) -> float:
        n = self.total + self.lost
        return self.lost / n if n else 0.0


class TelemetryTracker:
    """Holds the newest attitude and position; hands out a :class:`VehicleState` per step."""

    def __init__(self, stale_after_s: float) -> None:
        self.stale_after_s = stale_after_s
        self.stats = LinkStats()
        self._att: tuple[float, Vec3, Vec3] | None = None  # boot time, euler, rates
        self._pos: tuple[float, Vec3, Vec3] | None = None  # boot time, pos, vel
        self._att_rx = self._pos_rx = -math.inf
        self._att_new = self._pos_new = False
        self._used_t = -math.inf

    def attitude(self, boot_s: float, euler_enu: Vec3, rates_flu: Vec3, rx_s: float) -> None:
        if self._att is not None and boot_s < self._att[0]:
            self.stats.rejected += 1
            return
        if self._att is None or boot_s > self._att[0]:
            self._att_new = True
        self._att = (boot_s, euler_enu, rates_flu)
        self._att_rx = rx_s

    def position(self, boot_s: float, pos_enu: Vec3, vel_enu: Vec3, rx_s: float) -> None:
        if self._pos is not None and boot_s < self._pos[0]:
            self.stats.rejected += 1
            return
        if self._pos is None or boot_s > self._pos[0]:
            self._pos_new = True
        self._pos = (boot_s, pos_enu, vel_enu)
        self._pos_rx = rx_s

    def ready(self) -> bool:
        """Both attitude and position updated since the last :meth:`take`."""
        return self._att_new and self._pos_new

    def attitude_is_new(self) -> bool:
        return self._att_new

    def has_state(self) -> bool:
        return self._att is not None and self._pos is not None

    def take(self) -> VehicleState:
        """The current state (time = the attitude's autopilot time) and clear the new flags."""
        if self._att is None or self._pos is None:
            raise RuntimeError("no telemetry yet")
        self._att_new = self._pos_new = False
        t, euler, rates = self._att
        self._used_t = t
        return VehicleState(t, self._pos[1], self._pos[2], euler, rates)

    def stale(self, now_s: float) -> str | None:
        """Why the telemetry cannot be used at wall time ``now_s``, or None."""
        if self._att is None or self._pos is None:
            return "no attitude and local position yet"
        age = now_s - min(self._att_rx, self._pos_rx)
        if age > self.stale_after_s:
            which = "attitude" if self._att_rx <= self._pos_rx else "local position"
            return f"no {which} telemetry for {age:.2f} s"
        return None
