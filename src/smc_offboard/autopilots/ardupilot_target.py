"""ArduCopter's own attitude target under GUIDED body rates, as the offboard predicts it (no I/O).

ArduCopter does not hand SET_ATTITUDE_TARGET body rates to its rate loop as they are.
``input_rate_bf_roll_pitch_yaw_rads`` integrates them into its attitude target on the right
(``update_attitude_target``: ``q_t <- q_t (x) exp(w dt)``), and ``attitude_controller_run_quat``
makes the rate PIDs' target

    w_rate = P e + R(q_b* (x) q_t) w,        e = the rotation from the vehicle q_b to q_t,

with P = ATC_ANG_*_P (sqrt-controller, linear within ATC_ACCEL_*_MAX / 2 P^2, 0.47 rad at the
defaults). A kinematic disturbance (the paper's mismatched d4 in phi', theta', psi') turns the
vehicle and not that target, so ArduCopter's angle loop answers it by itself, on top of (and
against) the offboard's attitude loop: two integrating loops on one attitude.

The offboard knows every rate it sent, so it integrates the same target, from the vehicle's
attitude whenever ArduCopter relaxes it (landed, spooling: ``make_safe_ground_handling``,
``zero_throttle_and_relax_ac``), and sends what makes ``w_rate`` its own rate:

    w = R(q_t* (x) q_b) (w_des - P e_hat),

``e_hat`` split into thrust vector and heading as ``thrust_heading_rotation_angles`` does.
ArduCopter then follows ``w_des + P (e - e_hat)``: its angle loop is cancelled, up to the
prediction's error (its input shaping between messages, which the offboard's own ATC_ACCEL
limiter mirrors; the sqrt controller beyond its linear range). All vectors FLU here; the
callers convert.

After arming ArduCopter holds the motors at ground idle for ARMING_DELAY_SEC and spools up
over MOT_SPOOL_TIME, its attitude controller relaxed onto the vehicle all along
(``Copter::motors_output``, ``zero_throttle_and_relax_ac``); the prediction starts where
that ends (:func:`relaxed_s`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from smc_offboard.core.frames import (
    Quat,
    Vec3,
    quat_conj,
    quat_from_euler,
    quat_from_rotation_vector,
    quat_mul,
    quat_normalise,
    quat_rotate,
    rotation_vector,
)

#: ArduCopter's ARMING_DELAY_SEC (ArduCopter/config.h): motors at ground idle after arming.
ARMING_DELAY_S = 2.0
#: MOT_SPOOL_TIME's default (AP_MOTORS_SPOOL_UP_TIME_DEFAULT), when the parameter was not read.
SPOOL_TIME_DEFAULT_S = 0.5


def relaxed_s(params: Mapping[str, float]) -> float:
    """How long after arming ArduCopter keeps its attitude target on the vehicle:
    ARMING_DELAY_SEC + MOT_SPOOL_TIME."""
    return ARMING_DELAY_S + float(params.get("MOT_SPOOL_TIME", SPOOL_TIME_DEFAULT_S))


def thrust_heading_rotation(q_body: Quat, q_target: Quat, up: Vec3) -> tuple[Vec3, float, Quat]:
    """``AC_AttitudeControl::thrust_heading_rotation_angles`` before its yaw clamp: the error
    ArduCopter's angle P acts on (body frame, rad; x, y the rotation that tilts the thrust
    axis onto the target's, z the heading rotation left after it), the thrust-vector error
    angle and that tilt correction as a quaternion. ``up``: the thrust direction in the body
    frame of the quaternions ((0, 0, 1) in FLU, (0, 0, -1) in FRD)."""
    tv, bv = quat_rotate(q_target, up), quat_rotate(q_body, up)
    cx = bv[1] * tv[2] - bv[2] * tv[1]
    cy = bv[2] * tv[0] - bv[0] * tv[2]
    cz = bv[0] * tv[1] - bv[1] * tv[0]
    angle = math.acos(min(max(bv[0] * tv[0] + bv[1] * tv[1] + bv[2] * tv[2], -1.0), 1.0))
    n = math.sqrt(cx * cx + cy * cy + cz * cz)
    axis = up if n == 0.0 or angle == 0.0 else (cx / n, cy / n, cz / n)
    if n == 0.0:
        angle = 0.0
    ax, ay, az = quat_rotate(quat_conj(q_body), axis)
    corr = quat_from_rotation_vector((ax * angle, ay * angle, az * angle))
    ex, ey, _ = rotation_vector(corr)
    heading = quat_mul(quat_mul(quat_conj(corr), quat_conj(q_body)), q_target)
    return (ex, ey, rotation_vector(heading)[2]), angle, corr


class ArduCopterRateTarget:
    """The predicted ``_attitude_target`` of ArduCopter's attitude controller and the rate
    compensation that cancels ATC_ANG_*_P around it (module docstring)."""

    def __init__(self, angle_gain: Vec3) -> None:
        self.gain = angle_gain
        self.target: Quat | None = None
        self._sent: Vec3 = (0.0, 0.0, 0.0)

    def relax(self) -> None:
        """ArduCopter put its target at the vehicle (``relax_attitude_controllers``): the next
        :meth:`rates` starts the prediction from the attitude it is given."""
        self.target = None
        self._sent = (0.0, 0.0, 0.0)

    def rates(self, euler_rad: Vec3, desired_flu: Vec3, dt: float) -> Vec3:
        """The body rates (FLU, rad/s) to send so that ArduCopter's rate target is
        ``desired_flu``: the target first advanced over ``dt`` by the rate sent last."""
        q = quat_from_euler(euler_rad)
        if self.target is None:
            self.target = q
        else:
            w = self._sent
            self.target = quat_normalise(quat_mul(self.target, quat_from_rotation_vector(
                (w[0] * dt, w[1] * dt, w[2] * dt))))
        q_err = quat_mul(quat_conj(q), self.target)
        e, _, _ = thrust_heading_rotation(q, self.target, (0.0, 0.0, 1.0))
        k = self.gain
        v = (desired_flu[0] - k[0] * e[0], desired_flu[1] - k[1] * e[1],
             desired_flu[2] - k[2] * e[2])
        return quat_rotate(quat_conj(q_err), v)

    def sent(self, rates_flu: Vec3) -> None:
        """The rate that went out (after the caller's limits): what the target integrates."""
        self._sent = rates_flu
