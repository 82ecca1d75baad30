"""Offboard setpoints as typed values in the paper's frames (ENU/FLU), decoded from MAVLink by
:mod:`smc_sitl.mavlink_link`. NaN marks a component the sender asked to ignore (PX4's
convention); every component that is not ignored is finite (the codec rejects the rest)."""

from __future__ import annotations

from dataclasses import dataclass

from smc_offboard.frames import Quat
from smc_offboard.types import Vec3, Vec4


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
