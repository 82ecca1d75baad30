"""The output modes: what the controller's command (or the reference) becomes on the wire
(no I/O).

* ``actuator``: SET_ACTUATOR_CONTROL_TARGET group 0, (roll, pitch, yaw) torques in [-1, 1] and
  throttle in [0, 1] through :mod:`smc_offboard.actuator_normalisation` (PX4 <= 1.13; the
  built-in SITL).
* ``rates``: SET_ATTITUDE_TARGET with FRD body rates and normalised thrust; the rates are
  ``W^-1 (Psi'_ref + e'_manifold)`` from the SOSMC attitude channels (PX4 >= 1.14, ArduPilot).
* ``attitude``: SET_ATTITUDE_TARGET with the NED->FRD quaternion of (phi_ref, theta_ref,
  psi_ref) and normalised thrust (PX4, ArduPilot).
Thrust in both SET_ATTITUDE_TARGET modes is T divided by the full-scale thrust: 4 b Omega_max^2,
or ``m g / hover`` with the autopilot's hover throttle (:mod:`smc_offboard.offboard.calibration`).
* ``position``: no law runs here: SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED) with the
  reference's position, velocity, acceleration feed-forward and yaw (only the yaw rate
  ignored), flown by the autopilot's own PX4-style cascade (the ``px4_cascade`` baseline
  over MAVLink).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_offboard import frames
from smc_offboard.actuator_normalisation import FullScale, normalise
from smc_offboard.offboard.calibration import limit_tilt
from smc_offboard.types import Command, ControlStatus, Reference, Vec3, Vec4

OUTPUT_MODES = ("actuator", "rates", "attitude", "position")

#: SET_ATTITUDE_TARGET type_mask bits.
IGNORE_BODY_RATES = 1 | 2 | 4
IGNORE_ATTITUDE = 128


@dataclass(frozen=True, slots=True)
class ActuatorSetpoint:
    controls: Vec4  # roll, pitch, yaw, throttle
    clipped: bool


@dataclass(frozen=True, slots=True)
class AttitudeSetpoint:
    type_mask: int
    q_ned_frd: tuple[float, float, float, float]
    body_rates_frd_rad_s: Vec3
    thrust: float  # 0..1
    clipped: bool


#: SET_POSITION_TARGET_LOCAL_NED type_mask bits.
IGNORE_POSITION = 1 | 2 | 4
IGNORE_ACCELERATION = 64 | 128 | 256
IGNORE_YAW = 1024
IGNORE_YAW_RATE = 2048


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    type_mask: int
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    acc_ned_m_s2: Vec3
    yaw_ned_rad: float
    clipped: bool = False


Setpoint = ActuatorSetpoint | AttitudeSetpoint | PositionSetpoint


def position_setpoint(ref: Reference) -> PositionSetpoint:
    """The reference as SET_POSITION_TARGET_LOCAL_NED: position, velocity, acceleration, yaw."""
    return PositionSetpoint(IGNORE_YAW_RATE, frames.enu_to_ned(ref.pos_enu_m),
                            frames.enu_to_ned(ref.vel_enu_m_s), frames.enu_to_ned(ref.acc_enu_m_s2),
                            frames.yaw_enu_to_ned(ref.yaw_rad))


#: Zero velocity, nothing else: what starts a lockstep autopilot before the first reference.
NEUTRAL_POSITION = PositionSetpoint(IGNORE_POSITION | IGNORE_ACCELERATION | IGNORE_YAW
                                    | IGNORE_YAW_RATE, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                    (0.0, 0.0, 0.0), 0.0)


def _thrust01(cmd: Command, fs: FullScale, lo: float, hi: float) -> tuple[float, bool]:
    t = cmd.thrust_n / fs.thrust_n
    return min(max(t, lo), hi), not lo <= t <= hi


def make_setpoint(mode: str, cmd: Command, status: ControlStatus, fs: FullScale,
                  tilt_max_rad: float = math.inf,
                  thrust_range: tuple[float, float] = (0.0, 1.0)) -> Setpoint:
    """The setpoint of ``mode`` for one control step; ``attitude`` with its roll and pitch
    scaled together into ``tilt_max_rad`` (the autopilot's ANGLE_MAX / MPC_TILTMAX_AIR), the
    thrust of both SET_ATTITUDE_TARGET modes clipped to ``thrust_range``."""
    if mode == "actuator":
        controls = normalise(cmd, fs)
        tx, ty, tz = frames.flu_to_frd(cmd.torque_flu_nm)
        raw = (tx / fs.torque_xy_nm, ty / fs.torque_xy_nm, tz / fs.torque_z_nm,
               cmd.thrust_n / fs.thrust_n)
        clipped = any(abs(a - b) > 1e-12 for a, b in zip(raw, controls, strict=True))
        return ActuatorSetpoint(controls, clipped)
    thrust, clipped = _thrust01(cmd, fs, *thrust_range)
    if mode == "rates":
        rates = frames.flu_to_frd(status.body_rate_des_flu_rad_s)
        return AttitudeSetpoint(IGNORE_ATTITUDE, (1.0, 0.0, 0.0, 0.0), rates, thrust, clipped)
    if mode == "attitude":
        phi, theta, psi = status.attitude_ref_rad
        if math.isfinite(tilt_max_rad):
            phi, theta = limit_tilt(phi, theta, tilt_max_rad)
        q = frames.quat_enu_to_ned(frames.quat_from_euler((phi, theta, psi)))
        return AttitudeSetpoint(IGNORE_BODY_RATES, q, (0.0, 0.0, 0.0), thrust, clipped)
    if mode == "position":
        raise ValueError("the position output sends the reference (position_setpoint), not a "
                         "command")
    raise ValueError(f"unknown output mode {mode!r} (one of {', '.join(OUTPUT_MODES)})")
