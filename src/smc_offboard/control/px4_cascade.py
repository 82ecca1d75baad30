"""``px4_cascade`` as a controller: PX4's own loops (:mod:`smc_offboard.autopilots.px4_cascade`,
the code the SITL's PX4 personality flies) in series at the call rate, fed a
:class:`~smc_offboard.core.types.Reference` as a SET_POSITION_TARGET_LOCAL_NED stream feeds PX4.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from smc_offboard.autopilots.px4_cascade import (
    AttitudeConstants,
    AttitudeControl,
    PositionConstants,
    PositionControl,
    PositionState,
    RateConstants,
    RateControl,
    RateState,
    attitude_step,
    position_step,
    rate_step,
)
from smc_offboard.core.frames import euler_from_quat, quat_from_euler, wrap_pi
from smc_offboard.core.params import PX4CascadeGains, VehicleParams
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState


class CascadeLaw(NamedTuple):
    """The constants of :func:`cascade_step` (numbers and tuples only, so that
    :mod:`smc_offboard.sim.compiled` takes it as it is)."""

    pos: PositionConstants
    att: AttitudeConstants
    rate: RateConstants


class CascadeState(NamedTuple):
    """What :func:`cascade_step` carries from one call to the next."""

    pos: PositionState
    rate: RateState


def cascade_step(law: CascadeLaw, st: CascadeState, s: VehicleState, r: Reference,
                 dt: float) -> tuple[Command, ControlStatus, CascadeState]:
    """One call of :class:`PX4Cascade` (its docstring): pure, so that the compiled loop runs
    this very function."""
    q = quat_from_euler(s.euler_rad)
    yaw_sp = r.yaw_rad if math.isfinite(r.yaw_rad) else s.euler_rad[2]
    q_sp, thrust, _, pos = position_step(law.pos, st.pos, s.pos_enu_m, s.vel_enu_m_s, q,
                                         r.pos_enu_m, r.vel_enu_m_s, r.acc_enu_m_s2, yaw_sp,
                                         dt, False)
    rates_sp = attitude_step(law.att, q, q_sp, math.nan)
    torque, rate = rate_step(law.rate, st.rate, s.rates_flu_rad_s, rates_sp, dt, False)
    phi_sp, theta_sp, psi_sp = euler_from_quat(q_sp)
    phi, theta, psi = s.euler_rad
    w = s.rates_flu_rad_s
    zero = (0.0, 0.0, 0.0, 0.0)
    status = ControlStatus(
        zero,
        (s.pos_enu_m[2] - r.pos_enu_m[2], phi - phi_sp, theta - theta_sp, wrap_pi(psi - yaw_sp)),
        (s.vel_enu_m_s[2] - r.vel_enu_m_s[2], w[0] - rates_sp[0], w[1] - rates_sp[1],
         w[2] - rates_sp[2]),
        zero, zero, (phi_sp, theta_sp, psi_sp), rates_sp)
    return Command(thrust, torque), status, CascadeState(pos, rate)


class PX4Cascade:
    """PositionControl -> AttitudeControl -> RateControl, airborne (``landed=False``), at the
    call rate; the controller ``px4_cascade`` of :func:`smc_offboard.control.make_controller`
    (:func:`cascade_step` on the state its loops hold).

    The reference arrives as PX4 takes a SET_POSITION_TARGET_LOCAL_NED setpoint: position,
    velocity and acceleration feed-forward (ENU), yaw; a non-finite yaw holds the current
    heading. Status, per channel (z, phi, theta, psi): ``error`` = (z - z_ref, phi - phi_sp,
    theta - theta_sp, wrap(psi - yaw_sp)) with phi_sp, theta_sp the Euler angles of the
    attitude setpoint; ``error_rate`` = (w_z - w_z,ref, then the rate loop's errors p - p_sp,
    q - q_sp, r - r_sp in FLU body rates, not Euler-rate derivatives); ``sigma``, ``u_eq``,
    ``u_sw`` zero (no sliding surface); ``attitude_ref_rad`` the Euler angles of the attitude
    setpoint; ``body_rate_des_flu_rad_s`` the rate setpoint.
    """

    name = "px4_cascade"
    onboard = True  # the autopilot's loops: they see the estimate, only the reference is sent

    def __init__(self, gains: PX4CascadeGains, vehicle: VehicleParams) -> None:
        self.gains = gains
        self.att = AttitudeControl(gains.attitude)
        self.rate = RateControl(gains.attitude, vehicle)
        self.pos = PositionControl(gains.position, vehicle)
        self.law = CascadeLaw(self.pos.constants, self.att.constants, self.rate.constants)

    def reset(self) -> None:
        self.rate.reset()
        self.pos.reset()

    def state(self) -> CascadeState:
        """The state :func:`cascade_step` takes, as the loops hold it."""
        return CascadeState(self.pos.state, self.rate.state)

    def update(self, t: float, s: VehicleState, r: Reference, dt: float) -> tuple[
            Command, ControlStatus]:
        cmd, status, st = cascade_step(self.law, self.state(), s, r, dt)
        self.pos.state, self.rate.state = st.pos, st.rate
        return cmd, status
