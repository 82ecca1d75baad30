"""PX4's position -> attitude -> rate cascade, in ENU/FLU, no I/O: the autopilot's own loops.

One implementation for two users: the in-process controller
:class:`smc_offboard.control.px4_cascade.PX4Cascade` (``smc-sim --controller px4_cascade``), a
thin wrapper, and the SITL's inner loops (``smc_sitl.flight.FlightControl``), both with the
gains of ``params/gains/px4_cascade.yaml`` (:class:`~smc_offboard.core.params.PX4CascadeGains`).

* :class:`AttitudeControl`: quaternion attitude error -> body-rate setpoint (P, as PX4's
  ``AttitudeControl``; its reduced-attitude yaw de-prioritisation ``MC_YAW_WEIGHT`` when asked
  for, off (weight 1) in ``smc-sim``'s px4_cascade, 0.4 in the SITL's PX4 1.14+ personality).
* :class:`RateControl`: rate PID (derivative on measurement) -> angular acceleration, then
  ``tau = J a + omega x J omega`` (PX4 ``RateControl`` outputs normalised torque; here the gains are
  vehicle independent and the inertia maps them).
* :class:`PositionControl`: position P -> velocity PID -> acceleration -> thrust vector, tilt
  limited -> attitude setpoint and collective thrust (PX4 ``PositionControl``); per axis, NaN
  position falls back to velocity, NaN velocity to zero velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from smc_offboard.core.frames import (
    Quat,
    quat_conj,
    quat_from_matrix,
    quat_mul,
    quat_normalise,
    quat_rotate,
)
from smc_offboard.core.params import AttitudeGains, PositionGains, VehicleParams
from smc_offboard.core.types import Vec3


def _clip(v: float, lim: float) -> float:
    return -lim if v < -lim else lim if v > lim else v


def hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)``; the compiled loop runs CPython's own algorithm in its place
    (:func:`smc_offboard.sim.compiled.cpython_hypot`: numba's hypot differs in the last bit)."""
    return math.hypot(x, y)


def square(x: float) -> float:
    """``x ** 2`` as Python computes it (libm's ``pow``, not ``x * x``: they differ in the last
    bit); the compiled loop keeps the ``pow`` (:func:`smc_offboard.sim.compiled.libm_square`)."""
    return x ** 2


class AttitudeConstants(NamedTuple):
    """The constants of :func:`attitude_step`."""

    yaw_w: float
    k: Vec3
    rate_max: Vec3


def attitude_step(c: AttitudeConstants, q: Quat, q_sp: Quat, yawspeed: float) -> Vec3:
    """:meth:`AttitudeControl.update`: q, q_sp -> body-rate setpoint (pure)."""
    if c.yaw_w < 1.0:
        q_sp = _yaw_weighted(q, q_sp, c.yaw_w)
    e = quat_mul(quat_conj(q), q_sp)
    s = 2.0 if e[0] >= 0.0 else -2.0
    r = (s * c.k[0] * e[1], s * c.k[1] * e[2], s * c.k[2] * e[3])
    if math.isfinite(yawspeed):
        ez = quat_rotate(quat_conj(q), (0.0, 0.0, yawspeed))
        r = (r[0] + ez[0], r[1] + ez[1], r[2] + ez[2])
    return (_clip(r[0], c.rate_max[0]), _clip(r[1], c.rate_max[1]),
            _clip(r[2], c.rate_max[2]))


class AttitudeControl:
    """q, q_sp (FLU w.r.t. ENU) -> body-rate setpoint (FLU), per-axis P and rate limits.

    ``yaw_weight`` < 1 is PX4's ``MC_YAW_WEIGHT`` (``AttitudeControl.cpp``): the setpoint is
    split into the tilt that brings body z onto the desired one and a yaw about it; only
    ``yaw_weight`` of that yaw is asked for, with the yaw gain divided by it (so a pure yaw
    error keeps its small-angle gain), which lets roll and pitch go first. 1 (the default) is
    the full quaternion error. A finite ``yawspeed`` (``yaw_sp_move_rate``) is fed forward
    about the world vertical before the rate limits, as PX4 does (:func:`attitude_step`)."""

    def __init__(self, g: AttitudeGains, yaw_weight: float = 1.0) -> None:
        yaw_w = min(max(yaw_weight, 0.0), 1.0)
        kz = g.yaw_p / yaw_w if 1e-4 < yaw_w < 1.0 else g.yaw_p
        self.constants = AttitudeConstants(
            yaw_w, (g.roll_p, g.pitch_p, kz),
            (math.radians(g.rollrate_max_deg_s), math.radians(g.pitchrate_max_deg_s),
             math.radians(g.yawrate_max_deg_s)))

    def update(self, q: Quat, q_sp: Quat, yawspeed: float = math.nan) -> Vec3:
        return attitude_step(self.constants, q, q_sp, yawspeed)


def _quat_between(a: Vec3, b: Vec3) -> Quat:
    """Shortest rotation taking unit ``a`` onto unit ``b`` (PX4 ``Quaternion(src, dst)``)."""
    cx, cy, cz = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if cx * cx + cy * cy + cz * cz < 1e-12 and d < 0.0:  # opposite: any perpendicular axis
        ax = (abs(a[0]), abs(a[1]), abs(a[2]))
        o = (1.0, 0.0, 0.0) if ax[0] < ax[1] and ax[0] < ax[2] else (
            (0.0, 1.0, 0.0) if ax[1] < ax[2] else (0.0, 0.0, 1.0))
        return quat_normalise((0.0, a[1] * o[2] - a[2] * o[1], a[2] * o[0] - a[0] * o[2],
                               a[0] * o[1] - a[1] * o[0]))
    return quat_normalise((d + 1.0, cx, cy, cz))


def _yaw_weighted(q: Quat, q_sp: Quat, w: float) -> Quat:
    """PX4's reduced attitude: the tilt from body z to the desired z, then ``w`` of the
    remaining yaw about it (``qd = qd_red * (cos(w acos q_mix0), 0, 0, sin(w asin q_mix3))``)."""
    z = quat_rotate(q, (0.0, 0.0, 1.0))
    z_sp = quat_rotate(q_sp, (0.0, 0.0, 1.0))
    red = _quat_between(z, z_sp)
    if abs(red[1]) > 1.0 - 1e-5 or abs(red[2]) > 1.0 - 1e-5:
        return q_sp  # thrust exactly opposite: the full attitude (PX4's corner case)
    red = quat_mul(red, q)
    mix = quat_mul(quat_conj(red), q_sp)
    if mix[0] < 0.0:
        mix = (-mix[0], -mix[1], -mix[2], -mix[3])
    c, sz = min(max(mix[0], -1.0), 1.0), min(max(mix[3], -1.0), 1.0)
    return quat_mul(red, (math.cos(w * math.acos(c)), 0.0, 0.0, math.sin(w * math.asin(sz))))


class RateConstants(NamedTuple):
    """The constants of :func:`rate_step`."""

    kp: Vec3
    ki: Vec3
    kd: Vec3
    int_lim: float
    inertia: Vec3


class RateState(NamedTuple):
    """What :func:`rate_step` carries: the integrals, and the last rates (once ``started``)."""

    i: Vec3
    started: bool
    prev: Vec3


def _pid_axis(kp: float, ki: float, kd: float, lim: float, i: float, e: float, d: float,
              dt: float, landed: bool) -> tuple[float, float]:
    """One axis's output and integral: P on the error ``e``, the integral clipped to ``lim``
    (frozen on the ground), D on the measurement's change ``d``."""
    if not landed:
        i = _clip(i + ki * e * dt, lim)
    return kp * e + i - kd * d / dt, i


def rate_step(c: RateConstants, st: RateState, rates: Vec3, rates_sp: Vec3, dt: float,
              landed: bool) -> tuple[Vec3, RateState]:
    """:meth:`RateControl.update`: body-rate PID -> FLU torque (pure)."""
    prev = st.prev if st.started else rates
    kp, ki, kd, lim, i = c.kp, c.ki, c.kd, c.int_lim, st.i
    a0, i0 = _pid_axis(kp[0], ki[0], kd[0], lim, i[0], rates_sp[0] - rates[0],
                       rates[0] - prev[0], dt, landed)
    a1, i1 = _pid_axis(kp[1], ki[1], kd[1], lim, i[1], rates_sp[1] - rates[1],
                       rates[1] - prev[1], dt, landed)
    a2, i2 = _pid_axis(kp[2], ki[2], kd[2], lim, i[2], rates_sp[2] - rates[2],
                       rates[2] - prev[2], dt, landed)
    jx, jy, jz = c.inertia
    p, q, r = rates
    hx, hy, hz = jx * p, jy * q, jz * r
    return ((jx * a0 + q * hz - r * hy, jy * a1 + r * hx - p * hz, jz * a2 + p * hy - q * hx),
            RateState((i0, i1, i2), True, rates))


class RateControl:
    """Body-rate PID -> FLU torque (N m); the integral is frozen on the ground
    (:func:`rate_step` on the state this object holds)."""

    def __init__(self, g: AttitudeGains, vehicle: VehicleParams) -> None:
        self.constants = RateConstants(
            (g.rollrate_p, g.pitchrate_p, g.yawrate_p), (g.rollrate_i, g.pitchrate_i, g.yawrate_i),
            (g.rollrate_d, g.pitchrate_d, g.yawrate_d), g.rate_int_lim_rad_s2,
            (vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2))
        self.reset()

    def reset(self) -> None:
        self.state = RateState((0.0, 0.0, 0.0), False, (0.0, 0.0, 0.0))

    def update(self, rates: Vec3, rates_sp: Vec3, dt: float, landed: bool) -> Vec3:
        torque, self.state = rate_step(self.constants, self.state, rates, rates_sp, dt, landed)
        return torque


def attitude_from_thrust_dir(z_b: Vec3, yaw_enu_rad: float) -> Quat:
    """Attitude with body z along unit ``z_b`` and heading ``yaw`` (PX4 ``bodyzToAttitude``)."""
    y_c = (-math.sin(yaw_enu_rad), math.cos(yaw_enu_rad), 0.0)
    x_b = (y_c[1] * z_b[2] - y_c[2] * z_b[1], y_c[2] * z_b[0] - y_c[0] * z_b[2],
           y_c[0] * z_b[1] - y_c[1] * z_b[0])
    n = math.sqrt(square(x_b[0]) + square(x_b[1]) + square(x_b[2]))
    if n < 1e-6:  # thrust horizontal along the heading: any x_b in the plane will do
        x_b = (0.0, 0.0, 1.0) if abs(z_b[2]) < 0.9 else (1.0, 0.0, 0.0)
        n = 1.0
    x_b = (x_b[0] / n, x_b[1] / n, x_b[2] / n)
    y_b = (z_b[1] * x_b[2] - z_b[2] * x_b[1], z_b[2] * x_b[0] - z_b[0] * x_b[2],
           z_b[0] * x_b[1] - z_b[1] * x_b[0])
    return quat_from_matrix(((x_b[0], y_b[0], z_b[0]), (x_b[1], y_b[1], z_b[1]),
                             (x_b[2], y_b[2], z_b[2])))


@dataclass(frozen=True, slots=True)
class PositionOutput:
    q_sp: Quat
    thrust_n: float
    acc_sp_enu_m_s2: Vec3


class PositionConstants(NamedTuple):
    """The constants of :func:`position_step` (the gains' fields it reads, the vehicle's)."""

    xy_p: float
    z_p: float
    xy_vel_max_m_s: float
    z_vel_max_up_m_s: float
    z_vel_max_dn_m_s: float
    xy_vel_p: float
    xy_vel_i: float
    xy_vel_d: float
    z_vel_p: float
    z_vel_i: float
    z_vel_d: float
    vel_deriv_lp_hz: float
    acc_int_lim_m_s2: float
    mass: float
    gravity: float
    max_thrust: float
    tan_tilt: float


class PositionState(NamedTuple):
    """What :func:`position_step` carries: the velocity integrals, the last velocity (once
    ``started``) and the low-passed velocity derivative (MPC_VELD_LP)."""

    i: Vec3
    started: bool
    prev_v: Vec3
    vel_dot: Vec3


def _velocity_sp(kp: float, p_sp: float, p: float, v_sp: float) -> float:
    """One axis's velocity setpoint: P on a finite position setpoint plus the velocity
    feed-forward (NaN: none)."""
    ff = v_sp if math.isfinite(v_sp) else 0.0
    return kp * (p_sp - p) + ff if math.isfinite(p_sp) else ff


def _velocity_axis(kv: float, ki: float, kd: float, c: PositionConstants, a_lp: float,
                   i: float, vel_dot: float, v_sp: float, v: float, prev: float, acc_ff: float,
                   dt: float, landed: bool) -> tuple[float, float, float]:
    """One axis's velocity PID (D on the low-passed measured derivative) plus the acceleration
    feed-forward (NaN: none): (acceleration, integral, derivative)."""
    e = v_sp - v
    if not landed:
        i = _clip(i + ki * e * dt, c.acc_int_lim_m_s2)
    ff = acc_ff if math.isfinite(acc_ff) else 0.0
    vel_dot += a_lp * ((v - prev) / dt - vel_dot)
    return kv * e + i - kd * vel_dot + ff, i, vel_dot


def position_step(c: PositionConstants, st: PositionState, pos: Vec3, vel: Vec3, q: Quat,
                  pos_sp: Vec3, vel_sp: Vec3, acc_ff: Vec3, yaw_sp: float, dt: float,
                  landed: bool) -> tuple[Quat, float, Vec3, PositionState]:
    """:meth:`PositionControl.update` (pure): (attitude setpoint, thrust, acceleration
    setpoint, the next state)."""
    v0 = _velocity_sp(c.xy_p, pos_sp[0], pos[0], vel_sp[0])
    v1 = _velocity_sp(c.xy_p, pos_sp[1], pos[1], vel_sp[1])
    v2 = _velocity_sp(c.z_p, pos_sp[2], pos[2], vel_sp[2])
    nxy = hypot(v0, v1)
    if nxy > c.xy_vel_max_m_s:
        v0, v1 = v0 * c.xy_vel_max_m_s / nxy, v1 * c.xy_vel_max_m_s / nxy
    v2 = min(max(v2, -c.z_vel_max_dn_m_s), c.z_vel_max_up_m_s)
    prev = st.prev_v if st.started else vel
    a_lp = 1.0 - math.exp(-2.0 * math.pi * c.vel_deriv_lp_hz * dt)
    i, vd = st.i, st.vel_dot
    a0, i0, d0 = _velocity_axis(c.xy_vel_p, c.xy_vel_i, c.xy_vel_d, c, a_lp, i[0], vd[0], v0,
                                vel[0], prev[0], acc_ff[0], dt, landed)
    a1, i1, d1 = _velocity_axis(c.xy_vel_p, c.xy_vel_i, c.xy_vel_d, c, a_lp, i[1], vd[1], v1,
                                vel[1], prev[1], acc_ff[1], dt, landed)
    a2, i2, d2 = _velocity_axis(c.z_vel_p, c.z_vel_i, c.z_vel_d, c, a_lp, i[2], vd[2], v2,
                                vel[2], prev[2], acc_ff[2], dt, landed)
    fz = c.mass * max(a2 + c.gravity, 0.1 * c.gravity)
    fx, fy = c.mass * a0, c.mass * a1
    fxy = hypot(fx, fy)
    if fxy > fz * c.tan_tilt:
        shrink = fz * c.tan_tilt / fxy
        fx, fy = fx * shrink, fy * shrink
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    z_b = (fx / n, fy / n, fz / n)
    z_now = quat_rotate(q, (0.0, 0.0, 1.0))
    thrust = fx * z_now[0] + fy * z_now[1] + fz * z_now[2]
    thrust = min(max(thrust, 0.0), c.max_thrust)
    return (attitude_from_thrust_dir(z_b, yaw_sp), thrust, (a0, a1, a2),
            PositionState((i0, i1, i2), True, vel, (d0, d1, d2)))


class PositionControl:
    """Per-axis position / velocity / acceleration setpoint (ENU, NaN = unset) -> attitude + T
    (:func:`position_step` on the state this object holds)."""

    def __init__(self, g: PositionGains, vehicle: VehicleParams) -> None:
        self.g = g
        self.constants = PositionConstants(
            g.xy_p, g.z_p, g.xy_vel_max_m_s, g.z_vel_max_up_m_s, g.z_vel_max_dn_m_s, g.xy_vel_p,
            g.xy_vel_i, g.xy_vel_d, g.z_vel_p, g.z_vel_i, g.z_vel_d, g.vel_deriv_lp_hz,
            g.acc_int_lim_m_s2, vehicle.mass_kg, vehicle.gravity_m_s2, vehicle.max_thrust_n,
            math.tan(math.radians(g.tilt_max_deg)))
        self.reset()

    def reset(self) -> None:
        z3 = (0.0, 0.0, 0.0)
        self.state = PositionState(z3, False, z3, z3)

    def update(self, pos: Vec3, vel: Vec3, q: Quat, pos_sp: Vec3, vel_sp: Vec3, acc_ff: Vec3,
               yaw_sp: float, dt: float, landed: bool) -> PositionOutput:
        q_sp, thrust, acc, self.state = position_step(self.constants, self.state, pos, vel, q,
                                                      pos_sp, vel_sp, acc_ff, yaw_sp, dt, landed)
        return PositionOutput(q_sp, thrust, acc)
