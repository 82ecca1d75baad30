"""A group's plant on one (12, N) state array: :func:`smc_offboard.model.integrator.rk4_step`
over :func:`smc_offboard.model.dynamics.derivatives`, written out with preallocated buffers.

The same floating-point operations in the same order as the scalar code (so each sample is the
scalar simulator's bit for bit), with three exact savings: every operation writes into a buffer
(``out=``), the 12 states of a RK4 stage combine in one operation each, and what repeats is
computed once: the products the rotation's entries share, the input terms (held over the step),
and the row's rotation and Euler rates, which the controllers read too (:meth:`Plant.row`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from smc_offboard.model.dynamics import PlantConstants, PlantInput

Arr = np.ndarray
#: Disturbed channels (state index) and their values at a time.
Disturbance = Callable[[float], dict[int, Arr]]


class Plant:
    """The state ``x`` (12, N) of a group, stepped in place by :meth:`step`.

    After :meth:`row`: ``sin``, ``cos`` (3, N) of (phi, theta, psi), ``vel`` (3, N) the
    world-frame velocity R v and ``euler_rates`` (3, N) of the row's state (as
    :func:`~smc_offboard.model.dynamics.rotation` and
    :func:`~smc_offboard.model.dynamics.euler_rates` give them)."""

    def __init__(self, consts: PlantConstants, x0: list[Arr]) -> None:
        n = len(x0[0])
        self.c = consts
        self.x = np.array(x0, dtype=float)
        # sin and cos of (phi, theta, psi) interleaved: sf, cf, st, ct, sp, cp (pairs of
        # factors in one operation); ``sin``, ``cos`` are its (3, N) views
        self._trig, self._strig = np.empty((6, n)), np.empty((6, n))
        self.sin, self.cos = self._trig[0::2], self._trig[1::2]
        self.vel, self.euler_rates = np.empty((3, n)), np.empty((3, n))
        self._m = np.empty((3, 3, n))  # rotation R (row, column, sample)
        self._s = np.empty((12, n))  # a stage's state
        self._k = np.empty((4, 12, n))  # k1..k4
        self._v3 = np.empty((3, n))
        self._u = np.empty((4, n))  # T / m, tau_x / Ixx, tau_y / Iyy, tau_z / Izz
        self._p = np.empty((6, 2, n))  # pairs of products
        self._t = np.empty((2, n))

    def row(self) -> None:
        """The row's sin, cos, rotation, world velocity and Euler rates (of ``x``)."""
        x = self.x
        np.sin(x[9:12], out=self.sin)
        np.cos(x[9:12], out=self.cos)
        self._kinematics(x, self._trig, self.vel, self.euler_rates)

    def _kinematics(self, x: Arr, trig: Arr, vel: Arr, er: Arr) -> None:
        """R v into ``vel`` and eqs (23)-(25) into ``er`` (their operations in
        :func:`~smc_offboard.model.dynamics.derivatives`)."""
        m, p, v3 = self._m, self._p, self._v3
        mul, add, sub = np.multiply, np.add, np.subtract
        sc = trig[0:2]  # sf, cf
        st, ct, sp, cp = trig[2], trig[3], trig[4], trig[5]
        f, a, b, c, d, qsc = p  # f = (sf st, cf st); a = f cp; b = f sp; c = sc sp; d = sc cp
        mul(sc, st, out=f)
        mul(f, cp, out=a)
        mul(f, sp, out=b)
        mul(sc, sp, out=c)
        mul(sc, cp, out=d)
        mul(ct, trig[5:3:-1], out=m[0:2, 0])  # ct cp, ct sp
        sub(a[0], c[1], out=m[0, 1])  # sf st cp - cf sp
        add(a[1], c[0], out=m[0, 2])  # cf st cp + sf sp
        add(b[0], d[1], out=m[1, 1])  # sf st sp + cf cp
        sub(b[1], d[0], out=m[1, 2])  # cf st sp - sf cp
        np.negative(st, out=m[2, 0])
        mul(sc, ct, out=m[2, 1:3])  # sf ct, cf ct
        mul(m[:, 0], x[3], out=vel)
        mul(m[:, 1], x[4], out=v3)
        add(vel, v3, out=vel)
        mul(m[:, 2], x[5], out=v3)
        add(vel, v3, out=vel)
        P, Q, R = x[6], x[7], x[8]
        qs_rc = self._t[1]
        mul(Q, sc, out=qsc)  # Q sf, Q cf
        mul(R, sc, out=f)  # R sf, R cf
        add(qsc[0], f[1], out=qs_rc)
        mul(qs_rc, st, out=er[0])
        np.divide(er[0], ct, out=er[0])
        add(P, er[0], out=er[0])
        sub(qsc[1], f[0], out=er[1])
        np.divide(qs_rc, ct, out=er[2])

    def _derivatives(self, x: Arr, stage: int, t: float, disturbance: Disturbance,
                     wg: Any) -> Arr:
        """k of RK4 stage ``stage`` at state ``x`` (stage 0: the row, after :meth:`row`)."""
        k = self._k[stage]
        if stage == 0:
            trig = self._trig
            k[0:3] = self.vel
            k[9:12] = self.euler_rates
        else:
            trig = self._strig
            np.sin(x[9:12], out=trig[0::2])
            np.cos(x[9:12], out=trig[1::2])
            self._kinematics(x, trig, k[0:3], k[9:12])
        c, u = self.c, self._u
        a, b = self._t
        gsc = self._p[0]
        mul, add, sub = np.multiply, np.add, np.subtract
        vu, vv, vw, P, Q, R = x[3], x[4], x[5], x[6], x[7], x[8]
        st, ct = trig[2], trig[3]
        mul(c.g, trig[0:2], out=gsc)  # g sf, g cf
        mul(gsc, ct, out=gsc)
        mul(R, vv, out=k[3])  # (17)
        mul(Q, vw, out=a)
        sub(k[3], a, out=k[3])
        mul(c.g, st, out=a)
        add(k[3], a, out=k[3])
        mul(P, vw, out=k[4])  # (18)
        mul(R, vu, out=a)
        sub(k[4], a, out=k[4])
        sub(k[4], gsc[0], out=k[4])
        mul(Q, vu, out=k[5])  # (19)
        mul(P, vv, out=a)
        sub(k[5], a, out=k[5])
        sub(k[5], gsc[1], out=k[5])
        add(k[5], u[0], out=k[5])
        mul(c.a1, Q, out=k[6])  # (20)
        mul(k[6], R, out=k[6])
        add(k[6], u[1], out=k[6])
        mul(c.a2, Q, out=a)
        mul(a, wg, out=a)
        sub(k[6], a, out=k[6])
        mul(c.b1, P, out=k[7])  # (21)
        mul(k[7], R, out=k[7])
        add(k[7], u[2], out=k[7])
        mul(c.b2, P, out=b)
        mul(b, wg, out=b)
        add(k[7], b, out=k[7])
        mul(c.d1, P, out=k[8])  # (22)
        mul(k[8], Q, out=k[8])
        add(k[8], u[3], out=k[8])
        for i, val in disturbance(t).items():
            add(k[i], val, out=k[i])
        return k

    def step(self, t: float, h: float, u: PlantInput, disturbance: Disturbance) -> None:
        """One RK4 step of ``x`` from t to t + h with ``u`` held (after :meth:`row`)."""
        c, x, s, k = self.c, self.x, self._s, self._k
        np.multiply(u.thrust_n, c.inv_mass, out=self._u[0])
        np.multiply(u.torque_x_nm, c.inv_ixx, out=self._u[1])
        np.multiply(u.torque_y_nm, c.inv_iyy, out=self._u[2])
        np.multiply(u.torque_z_nm, c.inv_izz, out=self._u[3])
        wg = u.rotor_speed_sum_rad_s
        h2 = 0.5 * h
        self._derivatives(x, 0, t, disturbance, wg)
        for stage, (ts, hs) in enumerate(((t + h2, h2), (t + h2, h2), (t + h, h)), start=1):
            np.multiply(hs, k[stage - 1], out=s)
            np.add(x, s, out=s)
            self._derivatives(s, stage, ts, disturbance, wg)
        h6 = h / 6.0
        np.add(k[1], k[2], out=s)
        np.multiply(2.0, s, out=s)
        np.add(k[0], s, out=s)
        np.add(s, k[3], out=s)
        np.multiply(h6, s, out=s)
        np.add(x, s, out=x)
