"""What the autopilot will follow, from its own parameters, and the thrust scale of
SET_ATTITUDE_TARGET (no I/O).

Parameters read (names, units and "0 = none" as in the autopilots' sources):

* PX4: ``MPC_THR_HOVER`` (normalised collective thrust at hover, mc_pos_control:
  ``thrust = (a_z + g) MPC_THR_HOVER / g``), ``MC_ROLLRATE_MAX`` / ``MC_PITCHRATE_MAX`` /
  ``MC_YAWRATE_MAX`` (deg/s, the attitude controller's output limit, mc_att_control_params.c),
  ``MPC_TILTMAX_AIR`` (deg), ``MPC_THR_MIN`` / ``MPC_THR_MAX`` with ``MC_AIRMODE``: without
  airmode (0, the default) the control allocator only lowers thrust to fit torque, so at zero
  collective there is no attitude authority (ControlAllocationSequentialDesaturation); PX4's
  own position controller never commands below MPC_THR_MIN, and neither does the offboard then.
  ``MC_ROLL_P`` / ``MC_PITCH_P`` / ``MC_YAW_P`` (1/s): the attitude gain its rate loop is
  designed to follow.
* ArduCopter: ``MOT_THST_HOVER`` (throttle at hover in AP_Motors' linearised-thrust units:
  AC_PosControl's ``throttle = a / g * MOT_THST_HOVER``), ``ATC_RATE_R/P/Y_MAX`` (deg/s, 0 = no
  limit), ``ATC_ACCEL_R/P/Y_MAX`` (cdeg/s^2, 0 = no limit; ``ATC_ACC_R/P/Y_MAX`` in deg/s^2
  from 4.7), ``ANGLE_MAX`` (cdeg; ``ATC_ANGLE_MAX`` in deg from 4.7), all in
  AC_AttitudeControl.cpp / Copter's Parameters.cpp; ``GUID_OPTIONS`` bit 3 (8): the thrust of
  SET_ATTITUDE_TARGET is thrust, not a climb rate (ModeGuided); ``ATC_ANG_RLL/PIT/YAW_P`` (1/s),
  the angle loop's gain.

The ``rates`` output's attitude feedback is the SOSM manifold rate ``-c sig(e)``, whose slope at
e = 0 is ``c / sqrt(delta)`` (50 /s for the paper's roll gains, 100 /s yaw): several times what
the autopilots' rate loops follow (PX4 SIH's rate loop lags ~0.1 s; its own attitude gain is
6.5 /s). :func:`rate_surface_delta` widens delta so that the slope stays at the autopilot's own
attitude gain.

The thrust scale puts the vehicle's hover, ``m g``, at the autopilot's hover throttle:
``thrust01 = T * hover / (m g)``, i.e. a full scale of ``m g / hover``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from smc_offboard.core.params import VehicleParams
from smc_offboard.core.types import Vec3
from smc_offboard.wire import flight_modes as fm

PX4_PARAMS = ("MPC_THR_HOVER", "MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX",
              "MPC_TILTMAX_AIR", "MPC_THR_MIN", "MPC_THR_MAX", "MC_AIRMODE", "MC_ROLL_P",
              "MC_PITCH_P", "MC_YAW_P")
ARDUPILOT_PARAMS = ("MOT_THST_HOVER", "ATC_RATE_R_MAX", "ATC_RATE_P_MAX", "ATC_RATE_Y_MAX",
                    "ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX", "ATC_ACC_R_MAX",
                    "ATC_ACC_P_MAX", "ATC_ACC_Y_MAX", "ANGLE_MAX", "ATC_ANGLE_MAX",
                    "GUID_OPTIONS", "ATC_ANG_RLL_P", "ATC_ANG_PIT_P", "ATC_ANG_YAW_P",
                    "MOT_SPOOL_TIME")

#: GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET's thrust is thrust (else a climb-rate stick).
GUID_THRUST_AS_THRUST = 8

#: The vehicle file's hover throttle and the autopilot's differ by more than this: a warning.
HOVER_WARN_FRACTION = 0.15
#: ... by no more than this (the parameter's own precision): the file's exact full scale stays.
HOVER_AGREE_FRACTION = 0.01

_INF = math.inf


def params_for(autopilot: int) -> tuple[str, ...]:
    """The parameters to read from ``autopilot`` (MAV_AUTOPILOT)."""
    if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT_PARAMS
    if autopilot == fm.MAV_AUTOPILOT_PX4:
        return PX4_PARAMS
    return ()


@dataclass(frozen=True)
class Limits:
    """What the autopilot's attitude/rate loops follow: body rates (FRD roll, pitch, yaw,
    rad/s), their angular acceleration (rad/s^2), the tilt (rad); ``inf`` where none is set.
    ``hover_throttle``: its hover throttle (None if not read); ``sources``: the parameter each
    number came from."""

    rate_max_rad_s: Vec3 = (_INF, _INF, _INF)
    accel_max_rad_s2: Vec3 = (_INF, _INF, _INF)
    tilt_max_rad: float = _INF
    thrust_range: tuple[float, float] = (0.0, 1.0)
    attitude_gain: Vec3 = (_INF, _INF, _INF)  # the autopilot's attitude P (1/s), roll/pitch/yaw
    hover_throttle: float | None = None
    guid_options: int | None = None
    sources: dict[str, str] = field(default_factory=dict)


def _positive(p: Mapping[str, float], name: str) -> float | None:
    v = p.get(name)
    return float(v) if v is not None and math.isfinite(v) and v > 0.0 else None


def _first(p: Mapping[str, float], options: tuple[tuple[str, float], ...]) -> tuple[
        float, str | None]:
    """The first parameter of ``options`` (name, to-SI factor) that is set and > 0."""
    for name, factor in options:
        v = _positive(p, name)
        if v is not None:
            return v * factor, name
    return _INF, None


def limits_from_params(autopilot: int, p: Mapping[str, float]) -> Limits:
    """:class:`Limits` from the parameter values read (missing ones: no limit)."""
    deg, cdeg = math.radians(1.0), math.radians(0.01)
    sources: dict[str, str] = {}
    rate_opts: list[tuple[tuple[str, float], ...]]
    acc_opts: list[tuple[tuple[str, float], ...]]
    if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA:
        rate_opts = [(("ATC_RATE_R_MAX", deg),), (("ATC_RATE_P_MAX", deg),),
                     (("ATC_RATE_Y_MAX", deg),)]
        acc_opts = [(("ATC_ACC_R_MAX", deg), ("ATC_ACCEL_R_MAX", cdeg)),
                    (("ATC_ACC_P_MAX", deg), ("ATC_ACCEL_P_MAX", cdeg)),
                    (("ATC_ACC_Y_MAX", deg), ("ATC_ACCEL_Y_MAX", cdeg))]
        tilt_opts: tuple[tuple[str, float], ...] = (("ATC_ANGLE_MAX", deg), ("ANGLE_MAX", cdeg))
        hover_name = "MOT_THST_HOVER"
        gain_names = ("ATC_ANG_RLL_P", "ATC_ANG_PIT_P", "ATC_ANG_YAW_P")
    elif autopilot == fm.MAV_AUTOPILOT_PX4:
        rate_opts = [(("MC_ROLLRATE_MAX", deg),), (("MC_PITCHRATE_MAX", deg),),
                     (("MC_YAWRATE_MAX", deg),)]
        acc_opts = [(), (), ()]
        tilt_opts = (("MPC_TILTMAX_AIR", deg),)
        hover_name = "MPC_THR_HOVER"
        gain_names = ("MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P")
    else:
        return Limits()
    rates, accels = [], []
    for axis, ro, ao in zip("rpy", rate_opts, acc_opts, strict=True):
        r, rn = _first(p, ro)
        a, an = _first(p, ao)
        rates.append(r)
        accels.append(a)
        if rn:
            sources[f"rate_{axis}"] = rn
        if an:
            sources[f"accel_{axis}"] = an
    gains = tuple(_first(p, ((n, 1.0),)) for n in gain_names)
    for axis, (_, gn) in zip("rpy", gains, strict=True):
        if gn:
            sources[f"attitude_gain_{axis}"] = gn
    tilt, tn = _first(p, tilt_opts)
    if tn:
        sources["tilt"] = tn
    hover = _positive(p, hover_name)
    if hover is not None and hover < 1.0:
        sources["hover"] = hover_name
    else:
        hover = None
    guid = p.get("GUID_OPTIONS") if autopilot == fm.MAV_AUTOPILOT_ARDUPILOTMEGA else None
    lo, hi = 0.0, 1.0
    if autopilot == fm.MAV_AUTOPILOT_PX4 and not p.get("MC_AIRMODE"):
        lo = min(_positive(p, "MPC_THR_MIN") or 0.0, 0.5)
        hi = max(min(_positive(p, "MPC_THR_MAX") or 1.0, 1.0), lo)
        if lo > 0.0:
            sources["thrust_min"] = "MPC_THR_MIN (MC_AIRMODE 0)"
        if hi < 1.0:
            sources["thrust_max"] = "MPC_THR_MAX"
    return Limits((rates[0], rates[1], rates[2]), (accels[0], accels[1], accels[2]), tilt,
                  (lo, hi), (gains[0][0], gains[1][0], gains[2][0]), hover,
                  None if guid is None else int(guid), sources)


@dataclass(frozen=True)
class ThrustScale:
    """SET_ATTITUDE_TARGET's thrust = T / ``full_scale_n`` (clipped to 0..1)."""

    full_scale_n: float
    hover_throttle: float
    source: str
    vehicle_hover_throttle: float
    warning: str | None = None


def thrust_scale(vehicle: VehicleParams, limits: Limits) -> ThrustScale:
    """The full scale that puts ``m g`` at the autopilot's hover throttle; the vehicle file's
    own (``4 b Omega_max^2``) when the autopilot gave none or agrees to within
    :data:`HOVER_AGREE_FRACTION`; a warning when they differ by more than
    :data:`HOVER_WARN_FRACTION`."""
    weight = vehicle.mass_kg * vehicle.gravity_m_s2
    own = weight / vehicle.max_thrust_n
    hover = limits.hover_throttle
    name = limits.sources.get("hover", "")
    if hover is None:
        return ThrustScale(vehicle.max_thrust_n, own, "vehicle file", own)
    off = own / hover - 1.0
    warning = None
    if abs(off) > HOVER_WARN_FRACTION:
        warning = (f"the vehicle file's hover throttle m g / T_max = {own:.3f} disagrees with "
                   f"{name} = {hover:.3f} by {off:+.0%} (more than "
                   f"{HOVER_WARN_FRACTION:.0%}): thrust is scaled to {name}")
    if abs(off) <= HOVER_AGREE_FRACTION:
        return ThrustScale(vehicle.max_thrust_n, own, f"vehicle file (within "
                           f"{HOVER_AGREE_FRACTION:.0%} of {name} = {hover:g})", own)
    return ThrustScale(weight / hover, hover, name, own, warning)


def rate_surface_delta(c: float, delta: float, gain_max: float) -> float:
    """The regularisation delta of ``sig(e) = e (e^2 + delta^2)^(-1/4)`` that keeps the
    manifold rate's slope at e = 0, ``c / sqrt(delta)``, within ``gain_max`` (1/s); beyond
    ``|e| ~ delta`` the rate is ``c |e|^1/2`` as before."""
    if not math.isfinite(gain_max) or gain_max <= 0.0:
        return delta
    return max(delta, (c / gain_max) ** 2)


def _deg(v: float) -> float | None:
    return None if not math.isfinite(v) else math.degrees(v)


def calibration_record(limits: Limits, scale: ThrustScale, read: Mapping[str, float],
                       **extra: Any) -> dict[str, Any]:
    """metrics.json ``calibration``: the hover throttle used and its source, the limits
    applied (deg/s, deg/s^2, deg; None = none), the parameters as read."""
    rec: dict[str, Any] = {
        "hover_throttle": scale.hover_throttle, "hover_source": scale.source,
        "vehicle_hover_throttle": scale.vehicle_hover_throttle,
        "full_scale_thrust_n": scale.full_scale_n,
        "rate_max_deg_s": [_deg(v) for v in limits.rate_max_rad_s],
        "accel_max_deg_s2": [_deg(v) for v in limits.accel_max_rad_s2],
        "tilt_max_deg": _deg(limits.tilt_max_rad),
        "thrust_range": list(limits.thrust_range),
        "attitude_gain_1_s": [None if not math.isfinite(v) else v for v in limits.attitude_gain],
        "limit_sources": dict(limits.sources), "params": dict(read),
        "warnings": [] if scale.warning is None else [scale.warning]}
    rec.update(extra)
    return rec


class RateLimiter:
    """Body-rate commands kept inside what the autopilot follows: each axis within
    ``rate_max`` and moved by at most ``accel_max * dt`` per step (ArduCopter's input shaping
    does the same with ATC_ACCEL_*_MAX, ``input_shaping_ang_vel``)."""

    def __init__(self, limits: Limits) -> None:
        self.rate_max = limits.rate_max_rad_s
        self.accel_max = limits.accel_max_rad_s2
        self.last: Vec3 | None = None
        self.limited_steps = 0
        self.steps = 0

    def reset(self, rates: Vec3 | None = None) -> None:
        self.last = rates

    def __call__(self, rates: Vec3, dt: float) -> Vec3:
        out = []
        for i, w in enumerate(rates):
            lim = self.rate_max[i]
            v = min(max(w, -lim), lim)
            if self.last is not None and math.isfinite(self.accel_max[i]):
                step = self.accel_max[i] * dt
                v = min(max(v, self.last[i] - step), self.last[i] + step)
            out.append(v)
        res = (out[0], out[1], out[2])
        self.steps += 1
        if res != tuple(rates):
            self.limited_steps += 1
        self.last = res
        return res


def limit_tilt(phi: float, theta: float, tilt_max: float) -> tuple[float, float]:
    """(phi, theta) scaled down together so that the tilt ``acos(cos phi cos theta)`` stays
    within ``tilt_max``."""
    tilt = math.acos(max(-1.0, min(1.0, math.cos(phi) * math.cos(theta))))
    if tilt <= tilt_max or tilt == 0.0:
        return phi, theta
    # bisection on the common factor: the tilt of (k phi, k theta) is monotonic in k
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        t = math.acos(max(-1.0, min(1.0, math.cos(mid * phi) * math.cos(mid * theta))))
        lo, hi = (mid, hi) if t <= tilt_max else (lo, mid)
    return lo * phi, lo * theta


__all__ = ["ARDUPILOT_PARAMS", "GUID_THRUST_AS_THRUST",
           "Limits", "PX4_PARAMS", "RateLimiter", "ThrustScale", "calibration_record",
           "limit_tilt", "limits_from_params", "params_for",
           "rate_surface_delta", "thrust_scale"]
