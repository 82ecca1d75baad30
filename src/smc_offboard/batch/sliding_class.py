"""The paper's sliding-mode laws as a control class of a batch group: each sample's
:class:`~smc_offboard.control.sliding.SlidingModeController` on arrays, the same operations in
the same order (its attitude solve :mod:`smc_offboard.control.attitude_solve` itself); under
links stepped on each message that arrives (:meth:`SlidingClass.receivers`: the numbers of the
periods since the last one), each sample's filters and differentiator started at its first."""

from __future__ import annotations

import copy
import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from smc_offboard.batch import arrays
from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.arrays import col as _col
from smc_offboard.batch.control_class import ControlClass
from smc_offboard.batch.period_table import PeriodTable
from smc_offboard.batch.seen import Seen
from smc_offboard.batch.setup import SimSetup
from smc_offboard.control import attitude_solve
from smc_offboard.control.filters import CommandFilter, LowPass
from smc_offboard.control.sliding import make_sliding
from smc_offboard.control.surfaces import LinearSurface, SecondOrderSurface
from smc_offboard.core.params import SOSMCHGAGains, VehicleParams

# The scalar code, called with arrays of shape (N,) (its hints say float).
_body_acceleration: Any = attitude_solve.body_acceleration
_torques: Any = attitude_solve.torques


_LAWS: dict[tuple[str, Any], tuple[tuple[Any, ...], tuple[float, ...]] | None] = {}


def sliding_law(s: SimSetup) -> tuple[tuple[Any, ...], tuple[float, ...]] | None:
    """(surfaces, beta) of ``s``'s controller (they depend on the name and the gains only), or
    None if the gains do not fit it; remembered per (name, gains)."""
    key = (s.controller, s.gains)
    try:
        return _LAWS[key]
    except KeyError:
        pass
    except TypeError:  # unhashable gains: not remembered
        key = None  # type: ignore[assignment]
    try:
        c = make_sliding(s.controller, s.gains, s.vehicle, s.position_loop)  # type: ignore[arg-type]
        law: tuple[tuple[Any, ...], tuple[float, ...]] | None = (c.surfaces, c.beta)
    except ValueError:
        law = None
    if key is not None:
        if len(_LAWS) > 256:
            _LAWS.clear()
        _LAWS[key] = law
    return law


@functools.lru_cache(maxsize=256)
def _filter_coefficients(omega: float, zeta: float, dt: float) -> tuple[Any, Any]:
    return CommandFilter(omega, zeta).coefficients(dt)


@functools.lru_cache(maxsize=1024)
def _pole(gain: float, time_constant_s: float, dt: float) -> tuple[float, float]:
    """(a, K (1 - a)) of LowPass(K, T) stepped over dt."""
    a = LowPass(gain, time_constant_s).pole(dt)
    return a, gain * (1.0 - a)


class SlidingClass(ControlClass):
    """The paper's sliding-mode laws (:class:`~smc_offboard.control.sliding.
    SlidingModeController`) for a control class."""

    # per sample at its control period (a multiple of it under a link): :meth:`_period_constants`
    c: Arr
    d2: Arr
    lam: Arr
    hga_a: Arr
    hga_ka: Arr
    f_ad: Arr
    f_bd: Arr

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        super().__init__(setups, idx, models, plants)
        s0 = setups[0]
        # controller: surfaces for each sample's control period, reaching law, HGA, position
        # loop (the period h * decimation as sim.simulate computes it)
        self.periods = [self.h * s.decimation for s in setups]
        laws = [sliding_law(s) for s in setups]
        self.second = isinstance(next(law for law in laws if law is not None)[0][0],
                                 SecondOrderSurface)
        self.neg_beta = -np.array([[law[1][i] for law in laws if law is not None]
                                   for i in range(4)], dtype=float)
        self.hga = s0.controller == "sosmc_hga"
        if self.hga:
            self.sigma_d = _col([s.gains.hga.sigma_d for s in setups  # type: ignore[attr-defined]
                                 if isinstance(s.gains, SOSMCHGAGains)])
        loops = [s.position_loop for s in setups]
        self.kp = _col([p.kp_xy_1_s2 for p in loops])
        self.kd = _col([p.kd_xy_1_s for p in loops])
        self.max_tilt = _col([p.max_tilt_rad for p in loops])
        self.min_tilt_cos = _col([p.min_tilt_cos for p in loops])
        self.periodic = PeriodTable(self.n_samples, self._period_constants)
        for name, a in self.periodic.at(1, np.arange(self.n_samples)).items():
            setattr(self, name, a)  # surfaces, HGA poles, command filters
        self.f_w2 = _col([p.filter_omega_rad_s * p.filter_omega_rad_s for p in loops])
        self.f_2zw = _col([2.0 * p.filter_zeta * p.filter_omega_rad_s for p in loops])
        self.reset()

    def _period_constants(self, steps: int, samples: list[int]) -> dict[str, Arr]:
        """The numbers of the samples at ``samples`` that depend on the control period, at
        ``steps`` periods (:class:`~smc_offboard.batch.period_table.PeriodTable`): the surfaces
        (c, delta^2 or lambda), the HGA poles and the command filters' coefficients."""
        dts = [self.periods[i] * steps for i in samples]
        setups = [self.setups[i] for i in samples]
        out: dict[str, Arr] = {}
        surfs = [[surf.for_period(dt) for surf in sliding_law(s)[0]]  # type: ignore[index]
                 for s, dt in zip(setups, dts, strict=True)]
        if self.second:  # per channel (z, phi, theta, psi) x sample
            out["c"] = np.array([[f[i].c for f in surfs] for i in range(4)], dtype=float)
            delta = np.array([[f[i].delta for f in surfs] for i in range(4)], dtype=float)
            out["d2"] = delta * delta
        else:
            assert all(isinstance(f[0], LinearSurface) for f in surfs)
            out["lam"] = np.array([[f[i].lam for f in surfs] for i in range(4)], dtype=float)
        if self.hga:
            hgas = [s.gains.hga for s in setups]  # type: ignore[attr-defined]
            poles = [[_pole(k, tc, dt) for k, tc in zip(
                g.gain.as_tuple(), g.time_constant_s.as_tuple(), strict=True)]
                for g, dt in zip(hgas, dts, strict=True)]
            out["hga_a"] = np.array([[f[i][0] for f in poles] for i in range(4)], dtype=float)
            out["hga_ka"] = np.array([[f[i][1] for f in poles] for i in range(4)], dtype=float)
        coeffs = [_filter_coefficients(s.position_loop.filter_omega_rad_s,
                                       s.position_loop.filter_zeta, dt)
                  for s, dt in zip(setups, dts, strict=True)]
        out["f_ad"] = np.array([[[c[0][i][j] for c in coeffs] for j in range(2)]
                                for i in range(2)], dtype=float)
        out["f_bd"] = np.array([[c[1][i] for c in coeffs] for i in range(2)], dtype=float)
        return out

    def reset(self) -> None:
        super().reset()
        N = self.n_samples
        self._fx, self._fv = [np.zeros(N), np.zeros(N)], [np.zeros(N), np.zeros(N)]
        self._started = np.zeros(N, dtype=bool)  # the command filters have left
        self._hga_y = np.zeros((4, N))
        self._wg = np.zeros(N)
        self._diff_t = np.full(N, np.nan)  # the last control time per sample (differentiated)
        self._diff_e: tuple[Arr, ...] = (np.zeros(N), np.zeros(N), np.zeros(N))

    def _state(self) -> list[Arr]:
        return [*self._fx, *self._fv, self._started, self._hga_y, self._wg, self._diff_t,
                *self._diff_e]

    def _set_state(self, state: list[Arr]) -> None:
        fx0, fx1, fv0, fv1, self._started, self._hga_y, self._wg, self._diff_t = state[:8]
        self._fx, self._fv, self._diff_e = [fx0, fx1], [fv0, fv1], tuple(state[8:])

    def receivers(self, pos: Arr, steps: Arr) -> SlidingClass:
        out = copy.copy(self)
        out.n_samples = len(pos)
        for name, a in self.periodic.mixed(pos, steps).items():
            setattr(out, name, a)
        for name in ("neg_beta", "kp", "kd", "max_tilt", "min_tilt_cos", "f_w2", "f_2zw",
                     *(("sigma_d",) if self.hga else ())):
            setattr(out, name, getattr(self, name)[..., pos])
        out.vehicle = self.vehicle.subset(pos)
        out.load_state(self, pos)
        return out

    def load_state(self, whole: ControlClass, pos: Arr) -> None:
        assert isinstance(whole, SlidingClass)
        self._set_state([a[..., pos] for a in whole._state()])

    def store_state(self, whole: ControlClass, pos: Arr) -> None:
        assert isinstance(whole, SlidingClass)
        for a, b in zip(self._state(), whole._state(), strict=True):
            b[..., pos] = a

    @property
    def reads_euler_rates(self) -> bool:
        return self.euler_rates == "measured"

    # ------------------------------------------------------------------------------ control
    def _filters(self, u: tuple[Arr, Arr]) -> list[tuple[Arr, Arr, Arr]]:
        """Both command filters of the position loop (CommandFilter.update; a sample's first
        leaves from its u)."""
        first = ~self._started
        out = []
        for i in range(2):
            if first.all():
                self._fx[i], self._fv[i] = u[i], np.zeros_like(u[i])
                out.append((u[i], np.zeros_like(u[i]), np.zeros_like(u[i])))
                continue
            (a00, a01), (a10, a11) = self.f_ad
            x, v = self._fx[i], self._fv[i]
            nx = a00 * x + a01 * v + self.f_bd[0] * u[i]
            nv = a10 * x + a11 * v + self.f_bd[1] * u[i]
            dd = self.f_w2 * (u[i] - nx) - self.f_2zw * nv
            if first.any():
                nx, nv, dd = np.where(first, u[i], nx), np.where(first, 0.0, nv), np.where(
                    first, 0.0, dd)
            self._fx[i], self._fv[i] = nx, nv
            out.append((nx, nv, dd))
        self._started = np.ones(len(first), dtype=bool)
        return out

    def _differentiated(self, t: float | Arr, euler: tuple[Arr, Arr, Arr]) -> tuple[
            tuple[Arr, Arr, Arr] | None, Arr | None]:
        """EulerRateDifferentiator.update at t (per sample): the rates (None where none has
        one) and where they are (None: everywhere)."""
        phi, th, psi = euler
        valid = t > self._diff_t  # False at a sample's first (NaN)
        rates = None
        if valid.any():
            dt = t - self._diff_t
            pe = self._diff_e
            rates = ((phi - pe[0]) / dt, (th - pe[1]) / dt, arrays.wrap_pi(psi - pe[2]) / dt)
        self._diff_t, self._diff_e = np.full(len(phi), t), (phi, th, psi)
        return rates, None if valid.all() else valid

    def control(self, t: Any, seen: Seen) -> tuple[Arr, Arr, Arr, Arr]:
        """SlidingModeController.update on ``seen`` at time t (the row's, or each sample's
        message's): (T, tau_x, tau_y, tau_z)."""
        v = self.vehicle
        r = self.ref if self.ref is not None else self.traj(t)
        phi, th, psi = seen.euler
        P, Q, R = seen.rates
        sin, cos = seen.trig.sin, seen.trig.cos
        vel = seen.vel
        pos = seen.pos
        rates: tuple[Arr, Arr, Arr] | None = None
        valid: Arr | None = None  # where the rates hold (None: everywhere)
        if self.euler_rates == "measured":
            rates = seen.euler_rates
        elif self.euler_rates == "differentiated":
            rates, valid = self._differentiated(t, seen.euler)
        # position loop and flat mapping (control.flatmap)
        ax = r.acc_enu_m_s2[0] - self.kd * (vel[0] - r.vel_enu_m_s[0]) - self.kp * (
            pos[0] - r.pos_enu_m[0])
        ay = r.acc_enu_m_s2[1] - self.kd * (vel[1] - r.vel_enu_m_s[1]) - self.kp * (
            pos[1] - r.pos_enu_m[1])
        az_g = r.acc_enu_m_s2[2] + v.gravity_m_s2
        sp, cp = sin(psi), cos(psi)
        theta_c = arrays.atan2(ax * cp + ay * sp, az_g)
        phi_c = arrays.atan2((ax * sp - ay * cp) * np.cos(theta_c), az_g)
        lim = self.max_tilt
        phi_c = np.minimum(np.maximum(phi_c, -lim), lim)
        theta_c = np.minimum(np.maximum(theta_c, -lim), lim)
        (phr, phr_d, phr_dd), (thr, thr_d, thr_dd) = self._filters((phi_c, theta_c))
        self.phi_ref, self.theta_ref = phr, thr
        # sliding laws (control.sliding, control.surfaces)
        sf, cf = sin(phi), cos(phi)
        st, ct = sin(th), cos(th)
        qs_rc = Q * sf + R * cf
        if rates is None or valid is not None:
            rebuilt = (P + qs_rc * (st / ct), Q * cf - R * sf, qs_rc / ct)
            if rates is None:
                rates = rebuilt
            elif valid is not None:
                rates = tuple(  # type: ignore[assignment]
                    np.where(valid, a, b) for a, b in zip(rates, rebuilt, strict=True))
        phi_d, th_d, psi_d = rates
        E, ED = np.empty((4, len(phi))), np.empty((4, len(phi)))  # (channel, sample)
        sub = np.subtract
        sub(pos[2], r.pos_enu_m[2], out=E[0])
        sub(phi, phr, out=E[1])
        sub(th, thr, out=E[2])
        E[3] = arrays.wrap_pi(psi - r.yaw_rad)
        sub(vel[2], r.vel_enu_m_s[2], out=ED[0])
        sub(phi_d, phr_d, out=ED[1])
        sub(th_d, thr_d, out=ED[2])
        sub(psi_d, r.yaw_rate_rad_s, out=ED[3])
        if self.second:  # SecondOrderSurface.evaluate
            c, d2 = self.c, self.d2
            rr = E * E + d2
            q = np.float_power(rr, -0.25)
            sg = ED + c * E * q
            ueq = -c * (0.5 * E * E + d2) * (q / rr) * ED
        else:  # LinearSurface.evaluate
            sg = ED + self.lam * E
            ueq = -self.lam * ED
        usw = self.neg_beta * np.sign(sg)
        if self.hga:  # LowPass.update on every step, used inside the band
            y = self.hga_a * self._hga_y + self.hga_ka * usw
            self._hga_y = y
            usw = np.where(np.abs(sg) <= self.sigma_d, y, usw)
        cc = np.maximum(cf * ct, self.min_tilt_cos)
        thrust = v.mass_kg * (v.gravity_m_s2 + r.acc_enu_m_s2[2] + ueq[0] + usw[0]) / cc
        acc = (phr_dd + ueq[1] + usw[1], thr_dd + ueq[2] + usw[2],
               r.yaw_acc_rad_s2 + ueq[3] + usw[3])
        _, omega_dot = _body_acceleration(
            (sf, cf, st, ct), (P, Q, R), (phi_d, th_d, psi_d), acc)
        tx, ty, tz = _torques(v, (P, Q, R), omega_dot,
                                            self._wg)
        self._wg = arrays.rotor_speed_sum(arrays.inverse(
            (thrust, tx, ty, tz), v))
        return thrust, tx, ty, tz
