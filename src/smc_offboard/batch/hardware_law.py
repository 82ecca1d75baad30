"""The pieces of ``sosmc_hw`` (:mod:`smc_offboard.control.sosmc_hw`) that branch per value, on
arrays whose last axis is the sample: the translational observer and the robust exact
differentiator (:mod:`smc_offboard.control.observers`, H9-H15b), the super-twisting law
(:mod:`smc_offboard.control.super_twisting`, H4-H6) and the motor envelope
(:mod:`smc_offboard.control.saturation`, H7-H8).

Each repeats its scalar original operation for operation (same order, same rounding); Python's
``max``, ``min`` and ``clamp`` are ``np.where`` on the same comparisons (so that NaN and signed
zeros come out as there), ``x ** -0.25`` is ``np.float_power`` (libm's pow, as Python's) and
``math.sqrt`` numpy's (exact rounding in both): each sample's value is the scalar one bit for
bit (``tests/test_batch.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from smc_offboard.batch.arrays import Arr, wrap_pi
from smc_offboard.control.observers import VEL_BIAS_MAX_M_S
from smc_offboard.control.saturation import _INSIDE


def py_max(a: Any, b: Any) -> Arr:
    """Python's ``max(a, b)``: ``a`` unless ``b > a``."""
    return np.where(b > a, b, a)


def py_min(a: Any, b: Any) -> Arr:
    """Python's ``min(a, b)``: ``a`` unless ``b < a``."""
    return np.where(b < a, b, a)


def clamp(v: Arr, lo: Any, hi: Any) -> Arr:
    """:func:`smc_offboard.control.saturation.clamp` (a NaN passes through)."""
    return np.where(v < lo, lo, np.where(v > hi, hi, v))


def sign(x: Arr) -> Arr:
    """1, -1 or 0 (also for NaN), as the scalar ``sgn``."""
    return np.where(x > 0.0, 1.0, np.where(x < 0.0, -1.0, 0.0))


class TranslationArrays:
    """:class:`~smc_offboard.control.observers.TranslationObserver` of every sample: p, v, d, b
    of shape (3, N); the gains of each sample's control period ``dt`` (N,)."""

    def __init__(self, dt: Arr, k_p: Arr, k_v: Arr, k_d: Arr, bias_gain: Arr,
                 dist_max: Arr) -> None:
        self.dt, self.k_p, self.k_v, self.k_d, self.dist_max = dt, k_p, k_v, k_d, dist_max
        self.half_dt2 = 0.5 * dt * dt
        self.k_b = bias_gain * dt
        self.has_bias = self.k_b != 0.0
        self.p, self.v, self.d, self.b = (np.zeros((3, len(dt))) for _ in range(4))

    def start(self, pos: Arr, vel: Arr) -> None:
        """The first measurement (TranslationObserver.update with ``p`` None)."""
        self.p, self.v = pos.copy(), vel.copy()

    def update(self, pos: Arr, vel: Arr, acc: Arr) -> None:
        """One measurement (3, N) with the known acceleration ``acc`` held since the last."""
        dt = self.dt
        a = acc + self.d
        p_pred = self.p + dt * self.v + self.half_dt2 * a
        v_pred = self.v + dt * a
        innov = vel - self.b - v_pred
        self.v = v_pred + self.k_v * innov
        self.d = clamp(self.d + self.k_d * innov, -self.dist_max, self.dist_max)
        miss = pos - p_pred
        self.p = p_pred + self.k_p * miss
        if self.has_bias.any():
            self.b = np.where(self.has_bias, clamp(self.b - self.k_b * miss, -VEL_BIAS_MAX_M_S,
                                                   VEL_BIAS_MAX_M_S), self.b)

    def step(self, first: Arr, pos: Arr, vel: Arr, acc: Arr) -> None:
        """:meth:`start` where ``first`` (N,), :meth:`update` elsewhere."""
        if first.all():
            self.start(pos, vel)
        elif not first.any():
            self.update(pos, vel, acc)
        else:
            d, b = self.d, self.b
            self.update(pos, vel, acc)
            self.p, self.v = np.where(first, pos, self.p), np.where(first, vel, self.v)
            self.d, self.b = np.where(first, d, self.d), np.where(first, b, self.b)

    def take(self, pos: Arr) -> tuple[Arr, ...]:
        return self.p[:, pos], self.v[:, pos], self.d[:, pos], self.b[:, pos]

    def put(self, pos: Arr, state: tuple[Arr, ...]) -> None:
        for mine, part in zip((self.p, self.v, self.d, self.b), state, strict=True):
            mine[:, pos] = part

    def load(self, state: tuple[Arr, ...]) -> None:
        """The state of :meth:`take` at an index array (fresh arrays: kept, not copied)."""
        self.p, self.v, self.d, self.b = state


class DifferentiatorArrays:
    """:class:`~smc_offboard.control.observers.RobustDifferentiator` of phi, theta, psi (the
    last periodic) of every sample: x, z, u of shape (3, N)."""

    def __init__(self, dt: Arr, k1: Arr, k2: Arr) -> None:
        self.dt = dt
        self.band = dt * dt * k2
        self.hk1 = dt * k1
        self.hk1_sq = self.hk1 * self.hk1
        self.dtk2 = dt * k2
        self.x, self.z, self.u = (np.zeros((3, len(dt))) for _ in range(3))

    def start(self, f: Arr, u: Arr) -> Arr:
        """The first sample (update with ``_x`` None): the estimate u + z."""
        self.x, self.u = f.copy(), u.copy()
        return u + self.z

    def update(self, f: Arr, u: Arr) -> Arr:
        """One sample of the angles f and of the known part u of their rates (3, N); the
        estimates u + z of the rates."""
        dt = self.dt
        w = self.x + dt * (0.5 * (self.u + u) + self.z) - f
        w[2] = wrap_pi(w[2])
        aw = np.abs(w)
        inside = aw <= self.band
        s = np.where(w > 0.0, 1.0, -1.0)
        r = 0.5 * (-self.hk1 + np.sqrt(self.hk1_sq + 4.0 * (aw - self.band)))
        e = np.where(inside, 0.0, s * r * r)
        self.z = np.where(inside, self.z - w / dt, self.z - self.dtk2 * s)
        self.x = f + e
        self.u = u
        return u + self.z

    def step(self, first: Arr, f: Arr, u: Arr) -> Arr:
        """:meth:`start` where ``first`` (N,), :meth:`update` elsewhere: the estimates."""
        if first.all():
            return self.start(f, u)
        if not first.any():
            return self.update(f, u)
        z = self.z
        self.update(f, u)
        self.x, self.z = np.where(first, f, self.x), np.where(first, z, self.z)
        return u + self.z

    def take(self, pos: Arr) -> tuple[Arr, ...]:
        return self.x[:, pos], self.z[:, pos], self.u[:, pos]

    def put(self, pos: Arr, state: tuple[Arr, ...]) -> None:
        for mine, part in zip((self.x, self.z, self.u), state, strict=True):
            mine[:, pos] = part

    def load(self, state: tuple[Arr, ...]) -> None:
        """The state of :meth:`take` at an index array (fresh arrays: kept, not copied)."""
        self.x, self.z, self.u = state


def sig(x: Arr, eps: Arr) -> Arr:
    """:func:`smc_offboard.control.super_twisting.sig`."""
    return np.where((x != 0.0) | (eps != 0.0), x * np.float_power(x * x + eps * eps, -0.25),
                    0.0)


def sgn(x: Arr, eps: Arr) -> Arr:
    """:func:`smc_offboard.control.super_twisting.sgn`."""
    return np.where(eps == 0.0, sign(x), x / np.sqrt(x * x + eps * eps))


def twisting_step(v: Arr, sg: Arr, sigma: Arr, eps: Arr, k1: Arr, k2: Arr, v_max: Arr,
                  dt: Arr, blocked: Arr) -> Arr:
    """:meth:`SuperTwisting.integrate` of every channel and sample: the new integral v, with
    ``sg`` = sig(sigma, eps) already computed for the control."""
    reaching = k1 * np.abs(sg) > v_max
    dv = -k2 * sgn(sigma, eps) * dt
    held = reaching | (dv * blocked > 0.0)
    return np.where(held, v, clamp(v + dv, -v_max, v_max))


class Envelope:
    """:func:`smc_offboard.control.saturation.limit_command` for every sample's vehicle (its
    constants per sample, computed as there)."""

    def __init__(self, b: Arr, d: Arr, arm: Arr, omega_max: Arr, yaw_reserve: Arr) -> None:
        self.top = omega_max * omega_max
        self.margin = _INSIDE * self.top
        self.four_b = 4.0 * b
        self.cr = 1.0 / (2.0 * b * arm)
        self.share = 1.0 - yaw_reserve
        self.four_d = 4.0 * d

    def limit(self, thrust: Arr, tau: tuple[Arr, Arr, Arr]) -> tuple[Arr, Arr, Arr, Arr]:
        """The command nearest to (T, tau) inside the motor envelope (H7-H8)."""
        top, margin, cr = self.top, self.margin, self.cr
        ct = thrust / self.four_b
        room = py_max(py_min(ct, top - ct) - margin, 0.0)
        lim_rp = self.share * room / cr
        tx = clamp(tau[0], -lim_rp, lim_rp)
        ty = clamp(tau[1], -lim_rp, lim_rp)
        a, q = np.abs(tx) * cr, np.abs(ty) * cr
        lo = py_max(a + ct - top, q - ct) + margin
        hi = py_min(ct - a, top - ct - q) - margin
        cz = clamp(tau[2] / self.four_d, py_min(lo, 0.0), py_max(hi, 0.0))
        return thrust, tx, ty, self.four_d * cz

    def take(self, pos: Arr) -> Envelope:
        out = object.__new__(Envelope)
        for k, v in vars(self).items():
            setattr(out, k, v[pos])
        return out
