"""The flight envelope (issue 24 item 2): the limits checked at every control step on the
estimate, beyond which the offboard hands the vehicle to the autopilot's own position hold.

Pure: no I/O, no clock but the autopilot's time in the state. :meth:`Envelope.check` gives the
first limit breached (a :class:`Breach`: the limit, the value, the bound), or None:

- ``tilt``: the body z axis from the vertical, acos(cos phi cos theta);
- ``body rate``: |omega|;
- ``altitude``: above the take-off point, the floor in the scenario only (the take-off starts on
  the ground), the ceiling always;
- ``geofence``: a cylinder (horizontal distance) or a box (|east|, |north|) about the take-off
  point;
- ``tracking error``: |p - p_ref| in the scenario, beyond its bound longer than
  ``tracking_hold_s``;
- ``law output``: a non-finite command (:meth:`Envelope.non_finite`); ``saturation``: the
  thrust the setpoint carries pinned at the same end of its range (the mixer's throttle, or
  SET_ATTITUDE_TARGET's thrust range) longer than ``saturation_hold_s`` (:func:`pinned_side`;
  a law that chatters from one end to the other, as the paper's do, is not held there; in
  the take-off only once :data:`AIRBORNE_M` above the take-off point: a vehicle that does not
  lift off is the take-off's own watchdog's, ``takeoff_stall_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from smc_offboard.core.params import EnvelopeParams
from smc_offboard.core.types import Reference, Vec3, VehicleState
from smc_offboard.offboard.outputs import ActuatorSetpoint, AttitudeSetpoint, Setpoint

#: The phases in which the envelope is checked (the law, or the reference, has the vehicle).
CHECKED_PHASES = ("takeoff", "scenario")
#: In the take-off, the thrust pinned at an end counts only this high above the take-off point.
AIRBORNE_M = 0.1


@dataclass(frozen=True)
class Breach:
    """A limit breached at ``t_s`` (autopilot time) in ``phase``: ``value`` beyond ``bound``."""

    limit: str
    value: float
    bound: float
    unit: str
    t_s: float
    phase: str
    detail: str = ""

    def text(self) -> str:
        """One line: the limit, the value, the bound and by how much."""
        if not math.isfinite(self.value):
            return f"envelope breach: {self.limit}: {self.detail} in the {self.phase}"
        by = abs(self.value - self.bound)
        extra = f" ({self.detail})" if self.detail else ""
        return (f"envelope breach: {self.limit} {self.value:.3f} {self.unit} beyond "
                f"{self.bound:.3f} {self.unit} by {by:.3f} {self.unit}{extra} in the "
                f"{self.phase} at t = {self.t_s:.3f} s")

    def as_json(self) -> dict[str, Any]:
        """metrics.json ``envelope_breach``."""
        return {"limit": self.limit, "value": self.value if math.isfinite(self.value) else None,
                "bound": self.bound, "unit": self.unit, "t_s": self.t_s, "phase": self.phase,
                "detail": self.detail, "text": self.text()}


def pinned_side(sp: Setpoint, thrust_range: tuple[float, float]) -> int:
    """+1 / -1 when ``sp`` was clipped with its thrust at the top / bottom of its range (the
    mixer's throttle 0..1, SET_ATTITUDE_TARGET's ``thrust_range``), else 0."""
    if not sp.clipped:
        return 0
    if isinstance(sp, ActuatorSetpoint):
        thrust, (lo, hi) = sp.controls[3], (0.0, 1.0)
    elif isinstance(sp, AttitudeSetpoint):
        thrust, (lo, hi) = sp.thrust, thrust_range
    else:
        return 0
    if thrust >= hi - 1e-9:
        return 1
    return -1 if thrust <= lo + 1e-9 else 0


def tilt_rad(s: VehicleState) -> float:
    """The body z axis from the vertical."""
    phi, theta, _ = s.euler_rad
    return math.acos(max(-1.0, min(1.0, math.cos(phi) * math.cos(theta))))


class Envelope:
    """The limits of one flight and the timers of the held ones (tracking, saturation)."""

    def __init__(self, p: EnvelopeParams) -> None:
        self.p = p
        self._tracking_since: float | None = None
        self._pinned: tuple[int, float] | None = None  # side, since

    def non_finite(self, s: VehicleState, phase: str) -> Breach:
        """The law gave a non-finite command at ``s``."""
        return Breach("law output", math.nan, math.nan, "", s.t_s, phase,
                      f"non-finite command at t = {s.t_s:.3f} s")

    def check(self, s: VehicleState, ref: Reference, pinned: int, phase: str,
              takeoff_point: Vec3 = (0.0, 0.0, 0.0)) -> Breach | None:
        """The first limit ``s`` breaches with the reference ``ref`` (both in the scenario's
        frame) and the setpoint's thrust ``pinned`` at an end (:func:`pinned_side`), or None;
        heights and the fence are about ``takeoff_point`` (in that frame: its origin once the
        take-off anchored it)."""
        if phase not in CHECKED_PHASES:
            return None
        x, y, z = s.pos_enu_m
        about = VehicleState(s.t_s, (x - takeoff_point[0], y - takeoff_point[1],
                                     z - takeoff_point[2]), *s[2:])
        for b in (self._attitude(s, phase), self._position(about, phase),
                  self._tracking(s, ref, phase),
                  self._saturation(s, pinned if phase == "scenario"
                                   or about.pos_enu_m[2] > AIRBORNE_M else 0, phase)):
            if b is not None:
                return b
        return None

    def _attitude(self, s: VehicleState, phase: str) -> Breach | None:
        tilt = math.degrees(tilt_rad(s))
        if tilt > self.p.max_tilt_deg:
            return Breach("tilt", tilt, self.p.max_tilt_deg, "deg", s.t_s, phase)
        rate = math.degrees(math.sqrt(sum(w * w for w in s.rates_flu_rad_s)))
        if rate > self.p.max_body_rate_deg_s:
            return Breach("body rate", rate, self.p.max_body_rate_deg_s, "deg/s", s.t_s, phase)
        return None

    def _position(self, s: VehicleState, phase: str) -> Breach | None:
        x, y, z = s.pos_enu_m
        p = self.p
        if z > p.max_altitude_m:
            return Breach("altitude", z, p.max_altitude_m, "m", s.t_s, phase, "ceiling")
        if phase == "scenario" and z < p.min_altitude_m:
            return Breach("altitude", z, p.min_altitude_m, "m", s.t_s, phase, "floor")
        if p.fence == "cylinder":
            r = math.hypot(x, y)
            if r > p.fence_radius_m:
                return Breach("geofence", r, p.fence_radius_m, "m", s.t_s, phase,
                              "cylinder radius about the take-off point")
            return None
        for value, bound, axis in ((x, p.fence_half_x_m, "east"), (y, p.fence_half_y_m, "north")):
            if abs(value) > bound:
                return Breach("geofence", abs(value), bound, "m", s.t_s, phase,
                              f"box, {axis} of the take-off point")
        return None

    def _tracking(self, s: VehicleState, ref: Reference, phase: str) -> Breach | None:
        err = math.dist(s.pos_enu_m, ref.pos_enu_m)
        if phase != "scenario" or not err > self.p.max_tracking_error_m:
            self._tracking_since = None
            return None
        if self._tracking_since is None:
            self._tracking_since = s.t_s
        held = s.t_s - self._tracking_since
        if held < self.p.tracking_hold_s:
            return None
        return Breach("tracking error", err, self.p.max_tracking_error_m, "m", s.t_s, phase,
                      f"for {held:.2f} s")

    def _saturation(self, s: VehicleState, pinned: int, phase: str) -> Breach | None:
        if pinned == 0:
            self._pinned = None
            return None
        if self._pinned is None or self._pinned[0] != pinned:
            self._pinned = (pinned, s.t_s)
        held = s.t_s - self._pinned[1]
        if held < self.p.saturation_hold_s:
            return None
        end = "full" if pinned > 0 else "least"
        return Breach("saturation", held, self.p.saturation_hold_s, "s", s.t_s, phase,
                      f"the law's thrust clipped at {end} thrust")


__all__ = ["AIRBORNE_M", "CHECKED_PHASES", "Breach", "Envelope", "tilt_rad"]
