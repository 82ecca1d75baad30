"""Offboard setpoints as typed values in the paper's frames (ENU/FLU), decoded from MAVLink by
:mod:`smc_sitl.mavlink_decode`. NaN marks a component the sender asked to ignore (PX4's
convention); every component that is not ignored is finite (the codec rejects the rest)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_offboard.core import frames
from smc_offboard.core.frames import Quat
from smc_offboard.core.types import Vec3, Vec4


@dataclass(frozen=True, slots=True)
class ActuatorSetpoint:
    """SET_ACTUATOR_CONTROL_TARGET group 0: (roll, pitch, yaw) FRD in [-1, 1], throttle [0, 1]."""

    controls: Vec4


@dataclass(frozen=True, slots=True)
class AttitudeSetpoint:
    """SET_ATTITUDE_TARGET: attitude (FLU w.r.t. ENU) or body rates (FLU), collective 0..1."""

    q_enu_flu: Quat | None
    rates_flu_rad_s: Vec3
    thrust: float


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED: per-axis position / velocity / acceleration (ENU), yaw."""

    pos_enu_m: Vec3
    vel_enu_m_s: Vec3
    acc_enu_m_s2: Vec3
    yaw_enu_rad: float
    yaw_rate_enu_rad_s: float


Setpoint = ActuatorSetpoint | AttitudeSetpoint | PositionSetpoint


#: MAV_FRAME of SET_POSITION_TARGET_* setpoints
FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
FRAME_BODY_FRD = 12
FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_GLOBAL_TERRAIN_ALT_INT = 5, 6, 11
LOCAL_FRAMES = frozenset({FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED,
                          FRAME_BODY_OFFSET_NED, FRAME_BODY_FRD})
GLOBAL_FRAMES = frozenset({FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT,
                           FRAME_GLOBAL_TERRAIN_ALT_INT})


def _add(a: float, b: float) -> float:
    return a + b if a == a else a  # NaN (ignored) stays NaN


def resolve_local(sp: PositionSetpoint, frame: int, pos_enu_m: Vec3,
                  yaw_enu_rad: float) -> PositionSetpoint:
    """A SET_POSITION_TARGET_LOCAL_NED decoded as if LOCAL_NED (x, y, z -> ENU) made into the
    local frame, at the instant it arrives: LOCAL_OFFSET_NED positions are offsets from the
    vehicle; BODY_NED / BODY_OFFSET_NED / BODY_FRD x, y are forward, right in the vehicle's
    heading (z down), positions offsets from the vehicle. Yaw stays absolute."""
    if frame == FRAME_LOCAL_NED:
        return sp
    px, py, pz = sp.pos_enu_m
    if frame == FRAME_LOCAL_OFFSET_NED:
        pos = (_add(px, pos_enu_m[0]), _add(py, pos_enu_m[1]), _add(pz, pos_enu_m[2]))
        return PositionSetpoint(pos, sp.vel_enu_m_s, sp.acc_enu_m_s2, sp.yaw_enu_rad,
                                sp.yaw_rate_enu_rad_s)
    c, s = math.cos(yaw_enu_rad), math.sin(yaw_enu_rad)

    def rot(v: Vec3) -> Vec3:  # (right, forward, up) as decoded -> ENU
        r, f, u = v
        return (f * c + r * s, f * s - r * c, u)

    offs = rot(sp.pos_enu_m)
    pos = (_add(offs[0], pos_enu_m[0]), _add(offs[1], pos_enu_m[1]), _add(offs[2], pos_enu_m[2]))
    return PositionSetpoint(pos, rot(sp.vel_enu_m_s), rot(sp.acc_enu_m_s2), sp.yaw_enu_rad,
                            sp.yaw_rate_enu_rad_s)


def resolve_global(sp: PositionSetpoint, frame: int, home: tuple[float, float, float],
                   terrain_alt_m: float = 0.0) -> PositionSetpoint:
    """A SET_POSITION_TARGET_GLOBAL_INT decoded with ``pos_enu_m = (lat deg, lon deg, alt m)``
    made local: lat / lon about home, alt AMSL (GLOBAL_INT), above home (RELATIVE_ALT), or
    above the terrain (flat, at home's height + ``terrain_alt_m``)."""
    lat, lon, alt = sp.pos_enu_m
    lat0, lon0, alt0 = home
    x = y = z = math.nan
    if lat == lat and lon == lon:
        n, e, _ = frames.geodetic_to_ned(lat, lon, alt0, lat0, lon0, alt0)
        x, y = e, n
    if alt == alt:
        z = alt - alt0 if frame == FRAME_GLOBAL_INT else alt + (
            terrain_alt_m if frame == FRAME_GLOBAL_TERRAIN_ALT_INT else 0.0)
    return PositionSetpoint((x, y, z), sp.vel_enu_m_s, sp.acc_enu_m_s2, sp.yaw_enu_rad,
                            sp.yaw_rate_enu_rad_s)
