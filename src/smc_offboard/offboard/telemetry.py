"""Vehicle state from telemetry, with freshness and message-loss accounting (no I/O).

Attitude comes from ATTITUDE or ATTITUDE_QUATERNION, position and velocity from
LOCAL_POSITION_NED, already converted to the paper's frames by :mod:`smc_offboard.wire.link`.
A control step is due when both have been updated since the last step (so that in lockstep the
controller sees the state of one instant); a state older than ``stale_after_s`` of wall time, or
non-finite, never reaches the control law.

A simulator's ground truth (HIL_STATE_QUATERNION) is kept apart in :class:`TruthTracker`, for
the metrics only.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.types import Vec3, VehicleState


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


@dataclass
class _Sample:
    """The newest sample of one kind: autopilot time, two vectors, wall time of arrival."""

    boot_s: float = -math.inf
    a: Vec3 = (0.0, 0.0, 0.0)
    b: Vec3 = (0.0, 0.0, 0.0)
    rx_s: float = -math.inf
    seen: bool = False
    new: bool = False

    def update(self, boot_s: float, a: Vec3, b: Vec3, rx_s: float) -> bool:
        """Take a sample; False (and nothing changes) if it is older than the one held."""
        if self.seen and boot_s < self.boot_s:
            return False
        self.new = self.new or not self.seen or boot_s > self.boot_s
        self.boot_s, self.a, self.b, self.rx_s, self.seen = boot_s, a, b, rx_s, True
        return True


class TelemetryTracker:
    """Holds the newest attitude and position; hands out a :class:`VehicleState` per step."""

    def __init__(self, stale_after_s: float) -> None:
        self.stale_after_s = stale_after_s
        self.stats = LinkStats()
        self._att = _Sample()  # euler ENU/FLU, body rates FLU
        self._pos = _Sample()  # position ENU, velocity ENU
        #: A sample arrived that is not newer than the one held (a jittery link repeats or
        #: reorders them); the owner clears it.
        self.not_newer = False

    def attitude(self, boot_s: float, euler_enu: Vec3, rates_flu: Vec3, rx_s: float) -> None:
        self.not_newer = self.not_newer or (self._att.seen and boot_s <= self._att.boot_s)
        if not self._att.update(boot_s, euler_enu, rates_flu, rx_s):
            self.stats.rejected += 1

    def position(self, boot_s: float, pos_enu: Vec3, vel_enu: Vec3, rx_s: float) -> None:
        self.not_newer = self.not_newer or (self._pos.seen and boot_s <= self._pos.boot_s)
        if not self._pos.update(boot_s, pos_enu, vel_enu, rx_s):
            self.stats.rejected += 1

    def ready(self) -> bool:
        """Both attitude and position updated since the last :meth:`take`."""
        return self._att.new and self._pos.new

    def attitude_is_new(self) -> bool:
        return self._att.new

    def has_state(self) -> bool:
        return self._att.seen and self._pos.seen

    def has_attitude(self) -> bool:
        return self._att.seen

    def attitude_time(self) -> float:
        """The autopilot's time of the newest attitude (-inf before any)."""
        return self._att.boot_s

    def take_attitude_tick(self) -> bool:
        """A new attitude arrived (and is now taken) while no control step can run: one tick
        of a lockstep simulator waiting for the next setpoint."""
        new = self._att.new
        self._att.new = False
        return new

    def take(self, euler_rates_rad_s: Vec3 | None = None) -> VehicleState:
        """The current state (time = the attitude's autopilot time) and clear the new flags."""
        if not self.has_state():
            raise RuntimeError("no telemetry yet")
        self._att.new = self._pos.new = False
        a, p = self._att, self._pos
        return VehicleState(a.boot_s, p.a, p.b, a.a, a.b, euler_rates_rad_s)

    def stale(self, now_s: float) -> str | None:
        """Why the telemetry cannot be used at wall time ``now_s``, or None."""
        if not self.has_state():
            return "no attitude and local position yet"
        age = now_s - min(self._att.rx_s, self._pos.rx_s)
        if age > self.stale_after_s:
            which = "attitude" if self._att.rx_s <= self._pos.rx_s else "local position"
            return f"no {which} telemetry for {age:.2f} s"
        return None


class TruthTracker:
    """A simulator's ground truth (HIL_STATE_QUATERNION): the last ``keep_s`` of true states,
    read at a telemetry sample's time (:meth:`at`). Never given to the control law.

    A sample may come as the way to make it (:meth:`defer`): it is made, in arrival order, by
    :meth:`settle` or the next :meth:`at`, after the control step's setpoint has left."""

    #: deferred samples held at most (then settled at once): a flight with no step for long
    PENDING_MAX = 256

    def __init__(self, keep_s: float = 2.0) -> None:
        self.keep_s = keep_s
        self.samples: deque[VehicleState] = deque()
        self.received = 0
        self._pending: list[Callable[[], VehicleState | None]] = []

    def defer(self, make: Callable[[], VehicleState | None]) -> None:
        """A true state (None: not usable) made when next read."""
        self._pending.append(make)
        if len(self._pending) >= self.PENDING_MAX:
            self.settle()

    def settle(self) -> None:
        """Make the deferred samples, in arrival order."""
        pending, self._pending = self._pending, []
        for make in pending:
            s = make()
            if s is not None:
                self.add(s)

    def add(self, s: VehicleState) -> None:
        """A true state; one not newer than the last is ignored (out of order)."""
        h = self.samples
        if h and s.t_s <= h[-1].t_s:
            return
        self.received += 1
        h.append(s)
        while h[0].t_s < s.t_s - self.keep_s:
            h.popleft()

    def at(self, t_s: float, tol_s: float) -> VehicleState | None:
        """The true state at ``t_s``: a sample within 1 us, else interpolated linearly between
        the two around it (yaw across +-pi), else the nearest one within ``tol_s``; None if
        there is none."""
        if self._pending:
            self.settle()
        h = self.samples
        if not h:
            return None
        last = h[-1]  # the usual case: the newest sample, the telemetry's own instant
        if abs(last.t_s - t_s) <= EXACT_S and (len(h) == 1 or h[-2].t_s < t_s - EXACT_S):
            return VehicleState(t_s, *last[1:])
        after = next((i for i in range(len(h) - 1, -1, -1) if h[i].t_s < t_s - EXACT_S), None)
        after = 0 if after is None else after + 1  # first sample at or after t_s - 1 us
        if after < len(h) and abs(h[after].t_s - t_s) <= EXACT_S:
            return VehicleState(t_s, *h[after][1:])
        if 0 < after < len(h):
            a, b = h[after - 1], h[after]
            return _interpolate(a, b, (t_s - a.t_s) / (b.t_s - a.t_s), t_s)
        near = h[0] if after == 0 else h[-1]
        return VehicleState(t_s, *near[1:]) if abs(near.t_s - t_s) <= tol_s else None


#: Two time stamps this close are the same instant (ms telemetry against us ground truth).
EXACT_S = 1e-6


def _lerp(a: Vec3, b: Vec3, w: float) -> Vec3:
    return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))


def _interpolate(a: VehicleState, b: VehicleState, w: float, t_s: float) -> VehicleState:
    ea, eb = a.euler_rad, b.euler_rad
    yaw = wrap_pi(ea[2] + w * wrap_pi(eb[2] - ea[2]))
    return VehicleState(t_s, _lerp(a.pos_enu_m, b.pos_enu_m, w),
                        _lerp(a.vel_enu_m_s, b.vel_enu_m_s, w),
                        (ea[0] + w * (eb[0] - ea[0]), ea[1] + w * (eb[1] - ea[1]), yaw),
                        _lerp(a.rates_flu_rad_s, b.rates_flu_rad_s, w))
