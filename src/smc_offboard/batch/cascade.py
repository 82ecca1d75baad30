"""``px4_cascade`` (:class:`smc_offboard.control.px4_cascade.PX4Cascade`) on arrays of samples.

The same operations in the same order as the scalar PositionControl -> AttitudeControl ->
RateControl (airborne, ``MC_YAW_WEIGHT`` 1 as ``smc-sim`` flies it), the quaternion algebra
being :mod:`smc_offboard.core.frames` itself called with arrays. Two functions are numpy's rather
than Python's ``math``: ``hypot`` (CPython has its own algorithm) and ``asin`` (for the
reported pitch reference only); both differ from ``math`` by at most an ulp now and then,
and the cascade is a smooth law (no switching), so a sample's numbers stay within rounding of
the scalar simulator's (``tests/test_batch.py`` checks 1e-9).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr, atan2
from smc_offboard.batch.arrays import col as _col
from smc_offboard.batch.setup import SimSetup
from smc_offboard.batch.trig import Trig
from smc_offboard.core import frames
from smc_offboard.core.params import PX4CascadeGains, VehicleParams

_quat_mul: Any = frames.quat_mul
_quat_conj: Any = frames.quat_conj
_quat_rotate: Any = frames.quat_rotate


def _finite_or(v: Any, default: Any) -> Any:
    """``v`` where it is finite, else ``default`` (the reference may be floats or, held per
    sample, arrays)."""
    if np.isfinite(v).all():
        return v
    return np.where(np.isfinite(v), v, default)


def _clip(v: Arr, lim: Any) -> Arr:
    return np.where(v < -lim, -lim, np.where(v > lim, lim, v))


def quat_from_euler(phi: Arr, theta: Arr, psi: Arr, sin: Any, cos: Any) -> tuple[Arr, ...]:
    """:func:`smc_offboard.core.frames.quat_from_euler` elementwise."""
    hr, hp, hy = 0.5 * phi, 0.5 * theta, 0.5 * psi
    cr, sr = cos(hr), sin(hr)
    cp, sp = cos(hp), sin(hp)
    cy, sy = cos(hy), sin(hy)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def quat_from_matrix(m: tuple[tuple[Arr, Arr, Arr], ...]) -> tuple[Arr, ...]:
    """:func:`smc_offboard.core.frames.quat_from_matrix` elementwise (Shepperd's four branches)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    tr = m00 + m11 + m22
    s1 = 2.0 * np.sqrt(tr + 1.0)
    s2 = 2.0 * np.sqrt(1.0 + m00 - m11 - m22)
    s3 = 2.0 * np.sqrt(1.0 + m11 - m00 - m22)
    s4 = 2.0 * np.sqrt(1.0 + m22 - m00 - m11)
    b1 = tr > 0.0
    b2 = ~b1 & (m00 > m11) & (m00 > m22)
    b3 = ~b1 & ~b2 & (m11 > m22)
    cands = ((0.25 * s1, (m21 - m12) / s1, (m02 - m20) / s1, (m10 - m01) / s1),
             ((m21 - m12) / s2, 0.25 * s2, (m01 + m10) / s2, (m02 + m20) / s2),
             ((m02 - m20) / s3, (m01 + m10) / s3, 0.25 * s3, (m12 + m21) / s3),
             ((m10 - m01) / s4, (m02 + m20) / s4, (m12 + m21) / s4, 0.25 * s4))
    q = tuple(np.where(b1, a, np.where(b2, b, np.where(b3, c, d))) for a, b, c, d in
              zip(*cands, strict=True))
    flip = q[0] >= 0.0
    return tuple(np.where(flip, v, -v) for v in q)


def attitude_from_thrust_dir(z_b: tuple[Arr, Arr, Arr], yaw: Any, sin: Any,
                             cos: Any) -> tuple[Arr, ...]:
    """:func:`smc_offboard.control.px4_cascade.attitude_from_thrust_dir` elementwise."""
    y_c = (-sin(yaw), cos(yaw), 0.0)
    x_b = (y_c[1] * z_b[2] - y_c[2] * z_b[1], y_c[2] * z_b[0] - y_c[0] * z_b[2],
           y_c[0] * z_b[1] - y_c[1] * z_b[0])
    n = np.sqrt(x_b[0] ** 2 + x_b[1] ** 2 + x_b[2] ** 2)
    flat = n < 1e-6
    if flat.any():
        low = np.abs(z_b[2]) < 0.9
        x_b = (np.where(flat, np.where(low, 0.0, 1.0), x_b[0]), np.where(flat, 0.0, x_b[1]),
               np.where(flat, np.where(low, 1.0, 0.0), x_b[2]))
        n = np.where(flat, 1.0, n)
    x_b = (x_b[0] / n, x_b[1] / n, x_b[2] / n)
    y_b = (z_b[1] * x_b[2] - z_b[2] * x_b[1], z_b[2] * x_b[0] - z_b[0] * x_b[2],
           z_b[0] * x_b[1] - z_b[1] * x_b[0])
    return quat_from_matrix(((x_b[0], y_b[0], z_b[0]), (x_b[1], y_b[1], z_b[1]),
                             (x_b[2], y_b[2], z_b[2])))


class Cascade:
    """The cascade's gains per sample and its state (integrators, previous rates and
    velocities, the low-passed velocity derivative)."""

    def __init__(self, setups: Sequence[SimSetup], vehicles: Sequence[VehicleParams],
                 period: float) -> None:
        gains = [s.gains for s in setups]
        assert all(isinstance(g, PX4CascadeGains) for g in gains)
        att = [g.attitude for g in gains]  # type: ignore[attr-defined]
        pos = [g.position for g in gains]  # type: ignore[attr-defined]
        self.k_att = [_col([a.roll_p for a in att]), _col([a.pitch_p for a in att]),
                      _col([a.yaw_p for a in att])]
        self.rate_max = [_col([math.radians(getattr(a, f"{ax}rate_max_deg_s")) for a in att])
                         for ax in ("roll", "pitch", "yaw")]
        self.rate_k = [[_col([getattr(a, f"{ax}rate_{k}") for a in att])
                        for ax in ("roll", "pitch", "yaw")] for k in "pid"]
        self.rate_int_lim = _col([a.rate_int_lim_rad_s2 for a in att])
        self.inertia = [_col([v.ixx_kg_m2 for v in vehicles]),
                        _col([v.iyy_kg_m2 for v in vehicles]),
                        _col([v.izz_kg_m2 for v in vehicles])]
        self.kp = [_col([p.xy_p for p in pos]), _col([p.xy_p for p in pos]),
                   _col([p.z_p for p in pos])]
        self.kv = [_col([getattr(p, f"{ax}_vel_{k}") for p in pos]) for k in "pid"
                   for ax in ("xy", "xy", "z")]
        self.xy_vel_max = _col([p.xy_vel_max_m_s for p in pos])
        self.z_up, self.z_dn = _col([p.z_vel_max_up_m_s for p in pos]), _col(
            [p.z_vel_max_dn_m_s for p in pos])
        self.acc_int_lim = _col([p.acc_int_lim_m_s2 for p in pos])
        self.a_lp = _col([1.0 - math.exp(-2.0 * math.pi * p.vel_deriv_lp_hz * period)
                          for p in pos])
        self.mass = _col([v.mass_kg for v in vehicles])
        self.gravity = _col([v.gravity_m_s2 for v in vehicles])
        self.max_thrust = _col([v.max_thrust_n for v in vehicles])
        self.tan_tilt = _col([math.tan(math.radians(p.tilt_max_deg)) for p in pos])
        self.reset(len(setups))

    def reset(self, n: int) -> None:
        self._rate_i = [np.zeros(n) for _ in range(3)]
        self._rate_prev: tuple[Arr, ...] | None = None
        self._pos_i = [np.zeros(n) for _ in range(3)]
        self._vel_prev: tuple[Arr, ...] | None = None
        self._vel_dot = [np.zeros(n) for _ in range(3)]

    def update(self, x: list[Arr], vel: list[Arr], r: Any, dt: float) -> (
            tuple[tuple[Arr, Arr, Arr, Arr], Arr, Arr]):
        """PX4Cascade.update: ((T, tau), phi_sp, theta_sp)."""
        phi, th, psi = x[9], x[10], x[11]
        pairs = Trig(())  # each angle's sine and cosine in one call
        q = quat_from_euler(phi, th, psi, pairs.sin, pairs.cos)
        yaw_sp = _finite_or(r.yaw_rad, psi)
        q_sp, thrust = self._position((x[0], x[1], x[2]), tuple(vel), q, r, yaw_sp, dt)
        rates_sp = self._attitude(q, q_sp)
        torque = self._rates((x[6], x[7], x[8]), rates_sp, dt)
        w, qx, qy, qz = q_sp
        n = np.sqrt(w * w + qx * qx + qy * qy + qz * qz)
        w, qx, qy, qz = w / n, qx / n, qy / n, qz / n
        roll = atan2(2.0 * (w * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        s = 2.0 * (w * qy - qz * qx)
        pitch = np.arcsin(np.where(s > 1.0, 1.0, np.where(s < -1.0, -1.0, s)))
        return (thrust, *torque), roll, pitch  # type: ignore[return-value]

    def _position(self, pos: tuple[Arr, ...], vel: tuple[Arr, ...], q: tuple[Arr, ...], r: Any,
                  yaw_sp: Any, dt: float) -> tuple[tuple[Arr, ...], Arr]:
        vs: list[Any] = [0.0, 0.0, 0.0]
        for k in range(3):
            ff = _finite_or(r.vel_enu_m_s[k], 0.0)
            rp = r.pos_enu_m[k]
            vs[k] = (self.kp[k] * (rp - pos[k]) + ff if np.isfinite(rp).all() else
                     np.where(np.isfinite(rp), self.kp[k] * (rp - pos[k]) + ff, ff))
        nxy = np.hypot(vs[0], vs[1])
        fast = nxy > self.xy_vel_max
        if fast.any():
            vs[0] = np.where(fast, vs[0] * self.xy_vel_max / nxy, vs[0])
            vs[1] = np.where(fast, vs[1] * self.xy_vel_max / nxy, vs[1])
        vs[2] = np.minimum(np.maximum(vs[2], -self.z_dn), self.z_up)
        prev = self._vel_prev or vel
        acc = []
        kv, ki, kd = self.kv[0:3], self.kv[3:6], self.kv[6:9]
        for k in range(3):
            e = vs[k] - vel[k]
            self._pos_i[k] = _clip(self._pos_i[k] + ki[k] * e * dt, self.acc_int_lim)
            ff = _finite_or(r.acc_enu_m_s2[k], 0.0)
            self._vel_dot[k] = self._vel_dot[k] + self.a_lp * (
                (vel[k] - prev[k]) / dt - self._vel_dot[k])
            acc.append(kv[k] * e + self._pos_i[k] - kd[k] * self._vel_dot[k] + ff)
        self._vel_prev = vel
        fz = self.mass * np.maximum(acc[2] + self.gravity, 0.1 * self.gravity)
        fx, fy = self.mass * acc[0], self.mass * acc[1]
        fxy = np.hypot(fx, fy)
        tilted = fxy > fz * self.tan_tilt
        if tilted.any():
            shrink = fz * self.tan_tilt / np.where(tilted, fxy, 1.0)
            fx, fy = np.where(tilted, fx * shrink, fx), np.where(tilted, fy * shrink, fy)
        n = np.sqrt(fx * fx + fy * fy + fz * fz)
        z_b = (fx / n, fy / n, fz / n)
        z_now = _quat_rotate(q, (0.0, 0.0, 1.0))
        thrust = fx * z_now[0] + fy * z_now[1] + fz * z_now[2]
        thrust = np.minimum(np.maximum(thrust, 0.0), self.max_thrust)
        pairs = Trig(())
        trig: tuple[Any, Any] = (math.sin, math.cos) if isinstance(yaw_sp, float) else (
            pairs.sin, pairs.cos)
        return attitude_from_thrust_dir(z_b, yaw_sp, *trig), thrust

    def _attitude(self, q: tuple[Arr, ...], q_sp: tuple[Arr, ...]) -> tuple[Arr, Arr, Arr]:
        e = _quat_mul(_quat_conj(q), q_sp)
        s = np.where(e[0] >= 0.0, 2.0, -2.0)
        k = self.k_att
        r = (s * k[0] * e[1], s * k[1] * e[2], s * k[2] * e[3])
        return (_clip(r[0], self.rate_max[0]), _clip(r[1], self.rate_max[1]),
                _clip(r[2], self.rate_max[2]))

    def _rates(self, rates: tuple[Arr, Arr, Arr], rates_sp: tuple[Arr, Arr, Arr],
               dt: float) -> tuple[Arr, Arr, Arr]:
        prev = self._rate_prev or rates
        kp, ki, kd = self.rate_k
        acc = []
        for k in range(3):
            e = rates_sp[k] - rates[k]
            self._rate_i[k] = _clip(self._rate_i[k] + ki[k] * e * dt, self.rate_int_lim)
            acc.append(kp[k] * e + self._rate_i[k] - kd[k] * (rates[k] - prev[k]) / dt)
        self._rate_prev = rates
        jx, jy, jz = self.inertia
        p, q, r = rates
        hx, hy, hz = jx * p, jy * q, jz * r
        return (jx * acc[0] + q * hz - r * hy, jy * acc[1] + r * hx - p * hz,
                jz * acc[2] + p * hy - q * hx)
