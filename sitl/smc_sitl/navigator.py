"""Autonomous flight as a queue of legs (take off, go to, loiter, land), flown by the position
loop: each control period the navigator turns the current leg into a position setpoint with a
velocity feed-forward (a *carrot* that moves towards the leg's target at the leg's speed, so the
vehicle travels at the cruise speed and stops on the target). Pure, in the paper's frame (ENU),
simulated time; it knows no autopilot: a personality builds the legs (a mission, a return, a
reposition) and reads back which ones were reached.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

from smc_offboard.core.types import Vec3

NAN = math.nan
#: Vertical acceptance (m), as PX4's NAV_MC_ALT_RAD.
ALT_ACCEPT_M = 0.8


@dataclass(frozen=True, slots=True)
class Leg:
    """One piece of a flight. ``kind``: ``takeoff`` (climb to ``target[2]`` over the current
    x-y), ``goto`` (to ``target``; NaN x-y = stay), ``loiter`` (hold ``target`` -- NaN = where
    the previous leg ended -- for ``hold_s``, forever if negative), ``land`` (descend at
    ``speed`` over ``target`` x-y, NaN = here, until on the ground). ``yaw`` NaN: face the
    direction of travel on long legs, else keep the heading. ``tag``: reported when the leg
    starts and when it is done (a mission item's sequence number)."""

    kind: str
    target: Vec3 = (NAN, NAN, NAN)
    speed: float = 5.0
    yaw: float = NAN
    hold_s: float = 0.0
    accept_m: float = 2.0
    tag: int | None = None
    climb_m_s: float = 3.0
    sink_m_s: float = 1.5


@dataclass(slots=True)
class NavOutput:
    """What the position loop flies this period: position (ENU, NaN = free), velocity
    feed-forward, yaw; ``on_ground_ok``: the leg wants thrust on the ground (a take-off)."""

    pos_enu_m: Vec3
    vel_enu_m_s: Vec3
    yaw_enu_rad: float
    on_ground_ok: bool
    landing: bool


@dataclass
class Navigator:
    """The legs being flown; :meth:`update` once per control period."""

    legs: deque[Leg] = field(default_factory=deque)
    leg: Leg | None = None
    started: list[int] = field(default_factory=list)
    reached: list[int] = field(default_factory=list)
    finished: bool = True
    _carrot: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    _target: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    _yaw: float = 0.0
    _t_arrived: float | None = None
    _hold: tuple[float, float, float, float] | None = None
    _last_started: int | None = None

    def start(self, legs: list[Leg], pos: Vec3, yaw: float) -> None:
        """Fly ``legs`` from ``pos`` facing ``yaw``."""
        self.legs = deque(legs)
        self.leg = None
        self.finished = False
        self._hold = None
        self._carrot = list(pos)
        self._yaw = yaw
        self._next(pos, yaw)

    def _next(self, pos: Vec3, yaw: float) -> None:
        prev = self.leg
        if prev is not None and prev.tag is not None:
            self.reached.append(prev.tag)
        if not self.legs:
            self.leg = None
            self.finished = True
            end = self._target if prev is not None else list(pos)
            self._hold = (end[0], end[1], end[2], self._yaw)
            return
        leg = self.legs.popleft()
        self.leg = leg
        self._t_arrived = None
        if leg.tag is not None and leg.tag != self._last_started:
            self.started.append(leg.tag)
            self._last_started = leg.tag
        base = self._target if prev is not None else list(pos)
        tx, ty, tz = leg.target
        x = tx if math.isfinite(tx) else base[0]
        y = ty if math.isfinite(ty) else base[1]
        z = tz if math.isfinite(tz) else base[2]
        self._target = [x, y, z]
        if prev is None:
            self._carrot = list(pos)
        if math.isfinite(leg.yaw):
            self._yaw = leg.yaw
        elif leg.kind == "goto" and math.hypot(x - self._carrot[0], y - self._carrot[1]) > 1.0:
            self._yaw = math.atan2(y - self._carrot[1], x - self._carrot[0])

    def update(self, t: float, dt: float, pos: Vec3, yaw: float, landed: bool) -> NavOutput:
        """The setpoint of this period (``pos``, ``yaw``: the estimate; ``landed``: on the
        ground)."""
        leg = self.leg
        if leg is None:
            h = self._hold or (pos[0], pos[1], pos[2], yaw)
            self._hold = h
            return NavOutput((h[0], h[1], h[2]), (NAN, NAN, NAN), h[3], False, False)
        c, tg = self._carrot, self._target
        if leg.kind == "land":
            c[0], c[1] = tg[0], tg[1]
            c[2] = pos[2]
            if landed:
                self._next(pos, yaw)
            return NavOutput((c[0], c[1], NAN), (NAN, NAN, -leg.sink_m_s), self._yaw, False,
                             True)
        if leg.kind == "loiter":
            c[0], c[1], c[2] = tg
            if self._t_arrived is None:
                self._t_arrived = t
            if leg.hold_s >= 0.0 and t - self._t_arrived >= leg.hold_s - 1e-9:
                self._next(pos, yaw)
            return NavOutput((tg[0], tg[1], tg[2]), (NAN, NAN, NAN), self._yaw, False, False)
        # takeoff / goto: move the carrot towards the target
        if leg.kind == "takeoff":
            c[0], c[1] = tg[0], tg[1]
        vff = [0.0, 0.0, 0.0]
        dx, dy = tg[0] - c[0], tg[1] - c[1]
        d = math.hypot(dx, dy)
        step = leg.speed * dt
        if d > step:
            c[0] += dx / d * step
            c[1] += dy / d * step
            vff[0], vff[1] = dx / d * leg.speed, dy / d * leg.speed
        else:
            c[0], c[1] = tg[0], tg[1]
        dz = tg[2] - c[2]
        vz = leg.climb_m_s if dz > 0.0 else leg.sink_m_s
        if abs(dz) > vz * dt:
            c[2] += math.copysign(vz * dt, dz)
            vff[2] = math.copysign(vz, dz)
        else:
            c[2] = tg[2]
        at_target = c == tg
        if at_target and math.hypot(pos[0] - tg[0], pos[1] - tg[1]) <= leg.accept_m and (
                abs(pos[2] - tg[2]) <= ALT_ACCEPT_M):
            self._next(pos, yaw)
        return NavOutput((c[0], c[1], c[2]), (vff[0], vff[1], vff[2]), self._yaw,
                         leg.kind == "takeoff" or vff[2] > 0.0, False)

    def set_speed(self, speed: float) -> None:
        """A new horizontal speed for the current and the coming go-to legs."""
        if self.leg is not None and self.leg.kind == "goto":
            self.leg = replace(self.leg, speed=speed)
        self.legs = deque(replace(g, speed=speed) if g.kind == "goto" else g for g in self.legs)

    def take_events(self) -> tuple[list[int], list[int]]:
        """(tags started, tags reached) since the last call."""
        s, r = self.started, self.reached
        self.started, self.reached = [], []
        return s, r
