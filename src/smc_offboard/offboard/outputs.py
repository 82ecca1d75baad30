"""The output modes: what the controller's command (or the reference) becomes on the wire
(no I/O).

* ``actuator``: SET_ACTUATOR_CONTROL_TARGET group 0, (roll, pitch, yaw) torques in [-1, 1] and
  throttle in [0, 1] through :mod:`smc_offboard.autopilots.normalisation` (PX4 <= 1.13; the
  built-in SITL).
* ``rates``: SET_ATTITUDE_TARGET with FRD body rates and normalised thrust; the rates are
  ``W^-1 (Psi'_ref + e'_manifold)`` from the SOSMC attitude channels (PX4 >= 1.14, ArduPilot).
* ``attitude``: SET_ATTITUDE_TARGET with the NED->FRD quaternion of (phi_ref, theta_ref,
  psi_ref) and normalised thrust (PX4, ArduPilot). A controller that gives an Euler-rate
  feed-forward ``Psi'_ff`` (``sosmc_hw``: the reference's rates less the observed kinematic
  disturbance) has it carried as each autopilot takes it (:func:`attitude_feedforward`).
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

from smc_offboard.autopilots.normalisation import FullScale, normalise
from smc_offboard.control import attitude_solve
from smc_offboard.core import frames
from smc_offboard.core.types import Command, ControlStatus, Reference, Vec3, Vec4
from smc_offboard.offboard.calibration import limit_tilt

OUTPUT_MODES = ("actuator", "rates", "attitude", "position")

#: SET_ATTITUDE_TARGET type_mask bits.
IGNORE_BODY_RATES = 1 | 2 | 4
IGNORE_ROLL_PITCH_RATES = 1 | 2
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


#: How the Euler-rate feed-forward travels with an attitude: ``lead`` (PX4: roll and pitch
#: rates of SET_ATTITUDE_TARGET are discarded with an attitude, the yaw rate is a feed-forward
#: about the vertical, ``yaw_sp_move_rate``), ``body_rates`` (ArduCopter: all three body rates
#: are ``input_quaternion``'s angular-velocity feed-forward; a yaw rate alone is refused).
FEEDFORWARD_STYLES = ("lead", "body_rates")


def attitude_feedforward(att_ref: Vec3, euler_rate_ff: Vec3, gain: Vec3, style: str) -> tuple[
        Vec3, Vec3, int]:
    """(attitude (phi, theta, psi), FRD body rates, type_mask) that make an autopilot's
    attitude loop turn at ``euler_rate_ff`` = (phi', theta', psi') on top of its feedback.

    ``lead``: PX4's ``AttitudeControl::update`` gives ``omega_sp = K e + R^T e_z psi'_sp``. The
    yaw rate goes as that feed-forward; the rest of the body rate W^-1 Psi'_ff, (phi',
    c_phi theta', -s_phi theta') in FLU, is asked of the P loop by rotating the setpoint
    ahead of the reference by it over the gain K (MC_*_P): ``q_sp = q_ref (x) exp(w / 2K)``.
    An axis whose gain is unknown (inf) gets no lead.
    ``body_rates``: the reference attitude q with all three body rates; ArduCopter's
    ``input_quaternion`` uses ``attitude_desired_quat * ang_vel_body`` (q v q*, the body rates
    turned into NED) as its body-frame target rate and integrates it on the right of q, so the
    rates go as ``q* w q`` and that product gives back w = W^-1 Psi'_ff (at north, q* w q = w)."""
    phi, theta, _ = att_ref
    dphi, dth, dpsi = euler_rate_ff
    trig = (math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta))
    if style == "body_rates":
        w = attitude_solve.body_rates(trig, euler_rate_ff)
        q = frames.quat_enu_to_ned(frames.quat_from_euler(att_ref))
        return att_ref, frames.quat_rotate(frames.quat_conj(q), frames.flu_to_frd(w)), 0
    if style != "lead":
        raise ValueError(f"unknown feed-forward style {style!r} (one of "
                         f"{', '.join(FEEDFORWARD_STYLES)})")
    rest = attitude_solve.body_rates(trig, (dphi, dth, 0.0))
    v = tuple(r / k if math.isfinite(k) and k > 0.0 else 0.0
              for r, k in zip(rest, gain, strict=True))
    lead = frames.quat_from_rotation_vector((v[0], v[1], v[2]))
    q = frames.quat_mul(frames.quat_from_euler(att_ref), lead)
    return (frames.euler_from_quat(q), frames.flu_to_frd((0.0, 0.0, dpsi)),
            IGNORE_ROLL_PITCH_RATES)


def _thrust01(cmd: Command, fs: FullScale, lo: float, hi: float) -> tuple[float, bool]:
    t = cmd.thrust_n / fs.thrust_n
    return min(max(t, lo), hi), not lo <= t <= hi


def make_setpoint(mode: str, cmd: Command, status: ControlStatus, fs: FullScale,
                  tilt_max_rad: float = math.inf,
                  thrust_range: tuple[float, float] = (0.0, 1.0),
                  feedforward: tuple[Vec3, Vec3, str] | None = None) -> Setpoint:
    """The setpoint of ``mode`` for one control step; ``attitude`` with its roll and pitch
    scaled together into ``tilt_max_rad`` (the autopilot's ANGLE_MAX / MPC_TILTMAX_AIR) and,
    given ``feedforward`` = (Euler-rate feed-forward, attitude gain, style), carried as
    :func:`attitude_feedforward`; the thrust of both SET_ATTITUDE_TARGET modes clipped to
    ``thrust_range``."""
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
        att, rates, mask = status.attitude_ref_rad, (0.0, 0.0, 0.0), IGNORE_BODY_RATES
        if feedforward is not None:
            att, rates, mask = attitude_feedforward(att, *feedforward)
        phi, theta, psi = att
        if math.isfinite(tilt_max_rad):
            phi, theta = limit_tilt(phi, theta, tilt_max_rad)
        q = frames.quat_enu_to_ned(frames.quat_from_euler((phi, theta, psi)))
        return AttitudeSetpoint(mask, q, rates, thrust, clipped)
    if mode == "position":
        raise ValueError("the position output sends the reference (position_setpoint), not a "
                         "command")
    raise ValueError(f"unknown output mode {mode!r} (one of {', '.join(OUTPUT_MODES)})")
