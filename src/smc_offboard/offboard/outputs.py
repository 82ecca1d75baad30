"""The three output modes: what the controller's command becomes on the wire (no I/O).

* ``actuator``: SET_ACTUATOR_CONTROL_TARGET group 0, (roll, pitch, yaw) torques in [-1, 1] and
  throttle in [0, 1] through :mod:`smc_offboard.actuator_normalisation` (PX4 <= 1.13; the
  built-in SITL).
* ``rates``: SET_ATTITUDE_TARGET with FRD body rates and normalised thrust; the rates are
  ``W^-1 (Psi'_ref + e'_manifold)`` from the SOSMC attitude channels (PX4 >= 1.14, ArduPilot).
* ``attitude``: SET_ATTITUDE_TARGET with the NED->FRD quaternion of (phi_ref, theta_ref,
  psi_ref) and normalised thrust (PX4, ArduPilot).
Thrust in both SET_ATTITUDE_TARGET modes is T divided by the full-scale thrust 4 b Omega_max^2.
"""

from __future__ import annotations

from dataclasses import dataclass

from smc_offboard import frames
from smc_offboard.actuator_normalisation import FullScale, normalise
from smc_offboard.types import Command, ControlStatus, Vec3, Vec4

OUTPUT_MODES = ("actuator", "rates", "attitude")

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


Setpoint = ActuatorSetpoint | AttitudeSetpoint


def _thrust01(cmd: Command, fs: FullScale) -> tuple[float, bool]:
    t = cmd.thrust_n / fs.thrust_n
    return min(max(t, 0.0), 1.0), not 0.0 <= t <= 1.0


def make_setpoint(mode: str, cmd: Command, status: ControlStatus, fs: FullScale) -> Setpoint:
    """The setpoint of ``mode`` for one control step."""
    if mode == "actuator":
        controls = normalise(cmd, fs)
        tx, ty, tz = frames.flu_to_frd(cmd.torque_flu_nm)
        raw = (tx / fs.torque_xy_nm, ty / fs.torque_xy_nm, tz / fs.torque_z_nm,
               cmd.thrust_n / fs.thrust_n)
        clipped = any(abs(a - b) > 1e-12 for a, b in zip(raw, controls, strict=True))
        return ActuatorSetpoint(controls, clipped)
    thrust, clipped = _thrust01(cmd, fs)
    if mode == "rates":
        rates = frames.flu_to_frd(status.body_rate_des_flu_rad_s)
        return AttitudeSetpoint(IGNORE_ATTITUDE, (1.0, 0.0, 0.0, 0.0), rates, thrust, clipped)
    if mode == "attitude":
        q = frames.quat_enu_to_ned(frames.quat_from_euler(status.attitude_ref_rad))
        return AttitudeSetpoint(IGNORE_BODY_RATES, q, (0.0, 0.0, 0.0), thrust, clipped)
    raise ValueError(f"unknown output mode {mode!r} (one of {', '.join(OUTPUT_MODES)})")
