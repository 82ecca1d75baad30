"""Wind: steady plus Dryden turbulence (MIL-F-8785C), and the rotor drag through which it acts.

Low-altitude Dryden model (MIL-F-8785C, h in ft below 1000 ft, W20 the wind speed at 20 ft):

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

with the gust shapes (tau = L / V, V the speed at which the frozen field is swept past)

    H_u(s) ~ 1 / (1 + tau_u s)                    (longitudinal, along the mean wind)
    H_v(s) ~ (1 + sqrt(3) tau_v s) / (1 + tau_v s)^2   (lateral; H_w alike, vertical)

each scaled so that its stationary standard deviation is exactly sigma (the 1st-order filter
is stepped exactly as AR(1); the 2nd-order one by Euler-Maruyama, dt << tau). A hovering
vehicle sweeps the field at the mean wind speed: V = max(|mean wind|, 1 m/s).

Rotor (momentum) drag: the rotors' specific force opposes the air-relative velocity in the
rotor plane, ``a_body_xy = -k (v_body - R^T w_enu)_xy`` (PX4 EKF2's EKF2_MCOEF model).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from smc_offboard.conditions.schema import TurbulenceConditions, WindConditions
from smc_offboard.core.types import Vec3

FT = 0.3048
V_MIN_M_S = 1.0


def dryden_low_altitude(altitude_m: float, w20_m_s: float) -> tuple[Vec3, Vec3]:
    """((sigma_u, sigma_v, sigma_w) m/s, (L_u, L_v, L_w) m) of MIL-F-8785C below 1000 ft."""
    h = altitude_m / FT
    den = 0.177 + 0.000823 * h
    s_w = 0.1 * w20_m_s
    s_uv = s_w / den**0.4
    l_uv = h / den**1.2 * FT
    return (s_uv, s_uv, s_w), (l_uv, l_uv, h * FT)


class GustConstants(NamedTuple):
    """What :func:`gust_step` takes of :class:`DrydenGusts`."""

    a_u: float  # exp(-dt / tau_u)
    k_u: float  # s_u sqrt(1 - a_u^2)
    s_v: float
    s_w: float
    tau_v: float
    tau_w: float
    dt: float


#: the Dryden state: u, and (x1, x2) of the lateral and vertical second-order shapes
GustState = tuple[float, tuple[float, float], tuple[float, float]]


def _shape_step(sigma: float, tau: float, dt: float, x1: float, x2: float, n: float) -> tuple[
        float, float, float]:
    """One Euler-Maruyama step of H_v (or H_w): (x1, x2, the gust)."""
    s = sigma * sigma * tau  # white-noise intensity giving var(y) = sigma^2
    t2 = tau * tau
    x1n = x1 + dt * x2
    x2n = x2 + dt * (-x1 - 2.0 * tau * x2) / t2 + math.sqrt(s * dt) / t2 * n
    return x1n, x2n, x1n + math.sqrt(3.0) * tau * x2n


def gust_step(k: GustConstants, st: GustState, n: Any) -> tuple[GustState, Vec3]:
    """The gust state and velocity (u, v, w) after one step on the normals ``n[0:3]``."""
    u = k.a_u * st[0] + k.k_u * n[0]
    v1, v2, gv = _shape_step(k.s_v, k.tau_v, k.dt, st[1][0], st[1][1], n[1])
    w1, w2, gw = _shape_step(k.s_w, k.tau_w, k.dt, st[2][0], st[2][1], n[2])
    return (u, (v1, v2), (w1, w2)), (u, gv, gw)


def wind_of(mean: Vec3, along: tuple[float, float], g: Vec3) -> Vec3:
    """The ENU wind of the mean and the gust (u along the horizontal mean wind, v to its left)."""
    u, v, w = g
    ax, ay = along
    return (mean[0] + u * ax - v * ay, mean[1] + u * ay + v * ax, mean[2] + w)


class DrydenGusts:
    """Gust velocity (u along the mean wind, v lateral, w up), one :meth:`step` per dt."""

    def __init__(self, cfg: TurbulenceConditions, speed_m_s: float, dt_s: float,
                 rng: np.random.Generator) -> None:
        (self.s_u, self.s_v, self.s_w), (l_u, l_v, l_w) = dryden_low_altitude(
            cfg.altitude_m, cfg.w20_m_s)
        v = max(speed_m_s, V_MIN_M_S)
        self.tau = (l_u / v, l_v / v, l_w / v)
        self.dt = dt_s
        self.rng = rng
        self.a_u = math.exp(-dt_s / self.tau[0])
        self.u = self.s_u * rng.standard_normal()  # start in the stationary distribution
        self._x = [self._start(self.s_v, self.tau[1]), self._start(self.s_w, self.tau[2])]
        self._k = self.constants

    def _start(self, sigma: float, tau: float) -> list[float]:
        # stationary covariance of x1' = x2, tau^2 x2' = -x1 - 2 tau x2 + n (intensity S):
        # var x1 = S / (4 tau), var x2 = S / (4 tau^3), with S = sigma^2 tau
        s = sigma * sigma * tau
        return [math.sqrt(s / (4 * tau)) * self.rng.standard_normal(),
                math.sqrt(s / (4 * tau**3)) * self.rng.standard_normal()]

    @property
    def constants(self) -> GustConstants:
        return GustConstants(self.a_u, self.s_u * math.sqrt(1.0 - self.a_u**2), self.s_v,
                             self.s_w, self.tau[1], self.tau[2], self.dt)

    @property
    def state(self) -> GustState:
        (v1, v2), (w1, w2) = self._x
        return self.u, (v1, v2), (w1, w2)

    def step(self) -> Vec3:
        st, out = gust_step(self._k, self.state, self.rng.standard_normal(3))
        self.u, self._x = st[0], [list(st[1]), list(st[2])]
        return out


class Wind:
    """Steady wind + gusts in ENU; :meth:`step` once per plant step, :attr:`enu_m_s` between."""

    def __init__(self, cfg: WindConditions, dt_s: float, rng: np.random.Generator) -> None:
        self.mean = cfg.mean_enu_m_s
        self.enu_m_s: Vec3 = self.mean
        speed = math.hypot(self.mean[0], self.mean[1])
        # unit vectors of the gust frame: u along the horizontal mean wind, v to its left
        self._along = (self.mean[0] / speed, self.mean[1] / speed) if speed > 0 else (1.0, 0.0)
        self.gusts = (DrydenGusts(cfg.turbulence, speed, dt_s, rng)
                      if cfg.turbulence.model == "dryden" and cfg.turbulence.w20_m_s > 0
                      else None)

    def step(self) -> Vec3:
        if self.gusts is not None:
            self.enu_m_s = wind_of(self.mean, self._along, self.gusts.step())
        return self.enu_m_s
