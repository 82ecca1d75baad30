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


class AttitudeControl:
    """q, q_sp (FLU w.r.t. ENU) -> body-rate setpoint (FLU), per-axis P and rate limits.

    ``yaw_weight`` < 1 is PX4's ``MC_YAW_WEIGHT`` (``AttitudeControl.cpp``): the setpoint is
    split into the tilt that brings body z onto the desired one and a yaw about it; only
    ``yaw_weight`` of that yaw is asked for, with the yaw gain divided by it (so a pure yaw
    error keeps its small-angle gain), which lets roll and pitch go first. 1 (the default) is
    the full quaternion error. A finite ``yawspeed`` (``yaw_sp_move_rate``) is fed forward
    about the world vertical before the rate limits, as PX4 does."""

    def __init__(self, g: AttitudeGains, yaw_weight: float = 1.0) -> None:
        self.yaw_w = min(max(yaw_weight, 0.0), 1.0)
        kz = g.yaw_p / self.yaw_w if 1e-4 < self.yaw_w < 1.0 else g.yaw_p
        self.k = (g.roll_p, g.pitch_p, kz)
        self.rate_max = (math.radians(g.rollrate_max_deg_s), math.radians(g.pitchrate_max_deg_s),
                         math.radians(g.yawrate_max_deg_s))

    def update(self, q: Quat, q_sp: Quat, yawspeed: float = math.nan) -> Vec3:
        if self.yaw_w < 1.0:
            q_sp = _yaw_weighted(q, q_sp, self.yaw_w)
        e = quat_mul(quat_conj(q), q_sp)
        s = 2.0 if e[0] >= 0.0 else -2.0
        r = (s * self.k[0] * e[1], s * self.k[1] * e[2], s * self.k[2] * e[3])
        if math.isfinite(yawspeed):
            ez = quat_rotate(quat_conj(q), (0.0, 0.0, yawspeed))
            r = (r[0] + ez[0], r[1] + ez[1], r[2] + ez[2])
        return (_clip(r[0], self.rate_max[0]), _clip(r[1], self.rate_max[1]),
                _clip(r[2], self.rate_max[2]))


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


class RateControl:
    """Body-rate PID -> FLU torque (N m); the integral is frozen on the ground."""

    def __init__(self, g: AttitudeGains, vehicle: VehicleParams) -> None:
        self.kp = (g.rollrate_p, g.pitchrate_p, g.yawrate_p)
        self.ki = (g.rollrate_i, g.pitchrate_i, g.yawrate_i)
        self.kd = (g.rollrate_d, g.pitchrate_d, g.yawrate_d)
        self.int_lim = g.rate_int_lim_rad_s2
        self.inertia = (vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2)
        self.reset()

    def reset(self) -> None:
        self._i = [0.0, 0.0, 0.0]
        self._prev: Vec3 | None = None

    def update(self, rates: Vec3, rates_sp: Vec3, dt: float, landed: bool) -> Vec3:
        prev = self._prev or rates
        acc = [0.0, 0.0, 0.0]
        for k in range(3):
            e = rates_sp[k] - rates[k]
            if not landed:
                self._i[k] = _clip(self._i[k] + self.ki[k] * e * dt, self.int_lim)
            acc[k] = self.kp[k] * e + self._i[k] - self.kd[k] * (rates[k] - prev[k]) / dt
        self._prev = rates
        jx, jy, jz = self.inertia
        p, q, r = rates
        hx, hy, hz = jx * p, jy * q, jz * r
        return (jx * acc[0] + q * hz - r * hy, jy * acc[1] + r * hx - p * hz,
                jz * acc[2] + p * hy - q * hx)


def attitude_from_thrust_dir(z_b: Vec3, yaw_enu_rad: float) -> Quat:
    """Attitude with body z along unit ``z_b`` and heading ``yaw`` (PX4 ``bodyzToAttitude``)."""
    y_c = (-math.sin(yaw_enu_rad), math.cos(yaw_enu_rad), 0.0)
    x_b = (y_c[1] * z_b[2] - y_c[2] * z_b[1], y_c[2] * z_b[0] - y_c[0] * z_b[2],
           y_c[0] * z_b[1] - y_c[1] * z_b[0])
    n = math.sqrt(x_b[0] ** 2 + x_b[1] ** 2 + x_b[2] ** 2)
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


class PositionControl:
    """Per-axis position / velocity / acceleration setpoint (ENU, NaN = unset) -> attitude + T."""

    def __init__(self, g: PositionGains, vehicle: VehicleParams) -> None:
        self.g = g
        self.mass = vehicle.mass_kg
        self.gravity = vehicle.gravity_m_s2
        self.max_thrust = vehicle.max_thrust_n
        self.tan_tilt = math.tan(math.radians(g.tilt_max_deg))
        self.reset()

    def reset(self) -> None:
        self._i = [0.0, 0.0, 0.0]
        self._prev_v: Vec3 | None = None
        self._vel_dot = [0.0, 0.0, 0.0]  # low-passed velocity derivative (MPC_VELD_LP)

    def update(self, pos: Vec3, vel: Vec3, q: Quat, pos_sp: Vec3, vel_sp: Vec3, acc_ff: Vec3,
               yaw_sp: float, dt: float, landed: bool) -> PositionOutput:
        g = self.g
        kp = (g.xy_p, g.xy_p, g.z_p)
        vs = [0.0, 0.0, 0.0]
        for k in range(3):
            ff = vel_sp[k] if math.isfinite(vel_sp[k]) else 0.0
            vs[k] = kp[k] * (pos_sp[k] - pos[k]) + ff if math.isfinite(pos_sp[k]) else ff
        nxy = math.hypot(vs[0], vs[1])
        if nxy > g.xy_vel_max_m_s:
            vs[0], vs[1] = vs[0] * g.xy_vel_max_m_s / nxy, vs[1] * g.xy_vel_max_m_s / nxy
        vs[2] = min(max(vs[2], -g.z_vel_max_dn_m_s), g.z_vel_max_up_m_s)
        kv = (g.xy_vel_p, g.xy_vel_p, g.z_vel_p)
        ki = (g.xy_vel_i, g.xy_vel_i, g.z_vel_i)
        kd = (g.xy_vel_d, g.xy_vel_d, g.z_vel_d)
        prev = self._prev_v or vel
        a_lp = 1.0 - math.exp(-2.0 * math.pi * g.vel_deriv_lp_hz * dt)
        acc = [0.0, 0.0, 0.0]
        for k in range(3):
            e = vs[k] - vel[k]
            if not landed:
                self._i[k] = _clip(self._i[k] + ki[k] * e * dt, g.acc_int_lim_m_s2)
            ff = acc_ff[k] if math.isfinite(acc_ff[k]) else 0.0
            self._vel_dot[k] += a_lp * ((vel[k] - prev[k]) / dt - self._vel_dot[k])
            acc[k] = kv[k] * e + self._i[k] - kd[k] * self._vel_dot[k] + ff
        self._prev_v = vel
        fz = self.mass * max(acc[2] + self.gravity, 0.1 * self.gravity)
        fx, fy = self.mass * acc[0], self.mass * acc[1]
        fxy = math.hypot(fx, fy)
        if fxy > fz * self.tan_tilt:
            shrink = fz * self.tan_tilt / fxy
            fx, fy = fx * shrink, fy * shrink
        n = math.sqrt(fx * fx + fy * fy + fz * fz)
        z_b = (fx / n, fy / n, fz / n)
        z_now = quat_rotate(q, (0.0, 0.0, 1.0))
        thrust = fx * z_now[0] + fy * z_now[1] + fz * z_now[2]
        thrust = min(max(thrust, 0.0), self.max_thrust)
        return PositionOutput(attitude_from_thrust_dir(z_b, yaw_sp), thrust,
                              (acc[0], acc[1], acc[2]))
