"""``sosmc_hw`` as a control class of a batch group: each sample's
:class:`~smc_offboard.control.sosmc_hw.HardwareSOSMC` on arrays, the same operations in the same
order (its attitude solve :mod:`smc_offboard.control.attitude_solve` itself, its branching
pieces :mod:`smc_offboard.batch.hardware_law`), as ``sim.simulate`` flies it: on what it sees
at each sample's control period, or under links on each message that arrives over the periods
since the last (:meth:`HardwareClass.receivers`: the numbers of each multiple of the period),
without the rate output (H17-H19: not flown by the simulator).

The law does not read the Euler rates the loop offers (its observer H9-H11 makes its own), so
the three sources fly alike. A sample whose torques are not finite gets the last command again
with the observers stepped and the integrals held, as the scalar law's ``_hold``.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from smc_offboard.batch import arrays
from smc_offboard.batch.arrays import Arr
from smc_offboard.batch.control_class import ControlClass
from smc_offboard.batch.hardware_law import (
    DifferentiatorArrays,
    Envelope,
    TranslationArrays,
    clamp,
    py_max,
    sig,
    twisting_step,
)
from smc_offboard.batch.period_table import PeriodTable
from smc_offboard.batch.seen import Seen
from smc_offboard.batch.setup import SimSetup
from smc_offboard.control import attitude_solve
from smc_offboard.control.filters import CommandFilter, FilterStep
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.core.params import PositionLoopParams, SOSMCHWGains, VehicleParams
from smc_offboard.model.dynamics import axis_drag, rotation

# The scalar code, called with arrays of shape (N,) (its hints say float).
_rotation: Any = rotation
_axis_drag: Any = axis_drag
_body_acceleration: Any = attitude_solve.body_acceleration
_body_rates: Any = attitude_solve.body_rates
_gyroscopic: Any = attitude_solve.gyroscopic
_torques: Any = attitude_solve.torques

Law = dict[str, Any]

#: The translational observer's gains, in TranslationArrays' order.
_OBS_GAINS = ("k_p", "k_v", "k_d", "bias_gain", "dist_max")
#: The numbers of the law that depend on the control period.
_PERIODIC = ("c", "d2", "k1", "k2", "v_max", "eps", *_OBS_GAINS, "red_k1", "red_k2", "filter")
#: The per-sample numbers of the law that do not depend on the control period.
_FIXED = ("dt", "ff", "has_drag", "t_lo", "t_hi", "min_tilt_cos", "xy_kp", "xy_kd",
          "max_tilt", "hover")


@functools.lru_cache(maxsize=256)
def _filter_step(omega: float, zeta: float, dt: float) -> FilterStep:
    """The command filters' step for ``dt`` (a matrix exponential: once per value)."""
    return CommandFilter(omega, zeta).step_coefficients(dt)


def _law_of(gains: SOSMCHWGains, vehicle: VehicleParams, loop: PositionLoopParams,
            dt: float) -> Law:
    """The numbers of one sample's law at control period ``dt``, taken from the scalar law
    itself (its surfaces and layers retuned for ``dt``, its observers' gains for ``dt``)."""
    hw = HardwareSOSMC(gains, vehicle, loop)
    hw._retune(dt)
    obs = hw.observer
    k = obs._gains(dt)
    p = hw.loop.p
    return {
        "c": tuple(s.c for s in hw._active), "delta": tuple(s.delta for s in hw._active),
        "k1": tuple(s.k1 for s in hw.sta), "k2": tuple(s.k2 for s in hw.sta),
        "v_max": tuple(s.v_max for s in hw.sta), "eps": hw._eps,
        "red_k1": hw.observers[0].k1, "red_k2": hw.observers[0].k2,
        "k_p": k[0][0], "k_v": tuple(a[1] for a in k), "k_d": tuple(a[2] for a in k),
        "bias_gain": obs.bias_gain, "dist_max": obs.dist_max, "ff": gains.dist_feedforward,
        "drag": float(hw._drag), "t_lo": hw.thrust_range[0], "t_hi": hw.thrust_range[1],
        "yaw_reserve": gains.yaw_reserve_frac, "min_tilt_cos": hw.min_tilt_cos,
        "xy_kp": p.kp_xy_1_s2, "xy_kd": p.kd_xy_1_s, "max_tilt": p.max_tilt_rad,
        "filter": _filter_step(p.filter_omega_rad_s, p.filter_zeta, dt), "hover": hw._last.thrust_n}


_cached_law = functools.lru_cache(maxsize=1024)(_law_of)


def law(s: SimSetup, dt: float) -> Law:
    """:func:`_law_of` of ``s``, remembered per (gains, vehicle, position loop, dt)."""
    assert isinstance(s.gains, SOSMCHWGains)
    try:
        return _cached_law(s.gains, s.vehicle, s.position_loop, dt)
    except TypeError:  # unhashable: not remembered
        return _law_of(s.gains, s.vehicle, s.position_loop, dt)


class HardwareClass(ControlClass):
    """``sosmc_hw`` (:class:`~smc_offboard.control.sosmc_hw.HardwareSOSMC`) for a control
    class; per channel (z, phi, theta, psi) x sample arrays where the four run alike."""

    def __init__(self, setups: Sequence[SimSetup], idx: Arr | None,
                 models: Sequence[VehicleParams], plants: Sequence[VehicleParams]) -> None:
        super().__init__(setups, idx, models, plants)
        self.dt = np.array([self.h * s.decimation for s in setups], dtype=float)
        self.periodic = PeriodTable(self.n_samples, self._period_constants, _PERIODIC)
        one = self.periodic.at(1, np.arange(self.n_samples))  # (N,), or (channel, N)
        self.c, self.d2, self.k1, self.k2 = one["c"], one["d2"], one["k1"], one["k2"]  # H1, H12
        self.v_max, self.eps = one["v_max"], one["eps"]  # super-twisting (H4-H6, H12)
        self.obs_gains = [one[k] for k in _OBS_GAINS]  # H13-H15b
        self.red_gains = one["red_k1"], one["red_k2"]  # H9-H11
        self.filter = one["filter"]
        self.ff = one["ff"]
        self.has_drag = one["drag"] != 0.0  # H13b
        self.any_drag = bool(self.has_drag.any())
        self.t_lo, self.t_hi = one["t_lo"], one["t_hi"]
        self.min_tilt_cos = one["min_tilt_cos"]
        self.xy_kp, self.xy_kd = one["xy_kp"], one["xy_kd"]  # H16
        self.max_tilt = one["max_tilt"]
        self.hover = one["hover"]
        v = self.vehicle
        self.env = Envelope(v.thrust_coeff_n_s2, v.drag_coeff_nm_s2, v.arm_length_m,
                            v.omega_max_rad_s, one["yaw_reserve"])
        self.reset()

    def reset(self) -> None:
        super().reset()
        N = self.n_samples
        self.first = np.ones(N, dtype=bool)  # no estimate yet: the observers start on the next
        self.obs = TranslationArrays(self.dt, *self.obs_gains)
        self.red = DifferentiatorArrays(self.dt, *self.red_gains)
        self.fx, self.fv = np.zeros((2, N)), np.zeros((2, N))
        self.v_sta = np.zeros((4, N))
        self.acc, self.wg = np.zeros((3, N)), np.zeros(N)
        self.last = np.zeros((4, N))
        self.last[0] = self.hover

    def _state(self) -> list[Any]:
        return [self.fx, self.fv, self.v_sta, self.acc, self.wg, self.last]

    def load_state(self, whole: ControlClass, pos: Arr) -> None:
        assert isinstance(whole, HardwareClass)
        self.first = whole.first[pos]
        self.fx, self.fv, self.v_sta, self.acc, self.wg, self.last = (
            a[..., pos] for a in whole._state())
        self.obs.load(whole.obs.take(pos))
        self.red.load(whole.red.take(pos))

    def store_state(self, whole: ControlClass, pos: Arr) -> None:
        assert isinstance(whole, HardwareClass)
        whole.first[pos] = self.first
        for a, b in zip(self._state(), whole._state(), strict=True):
            b[..., pos] = a
        whole.obs.put(pos, self.obs.take(slice(None)))  # type: ignore[arg-type]
        whole.red.put(pos, self.red.take(slice(None)))  # type: ignore[arg-type]

    def _period_constants(self, steps: int, samples: list[int]) -> dict[str, Arr]:
        """The numbers of the law (:func:`law`, and ``d2``) of the samples at ``samples`` at
        ``steps`` control periods (:class:`~smc_offboard.batch.period_table.PeriodTable`)."""
        laws = [law(self.setups[i], float(self.dt[i]) * steps) for i in samples]
        cols = {name: np.array([lw[name] for lw in laws], dtype=float).T for name in laws[0]}
        delta = cols["delta"]
        cols["d2"] = delta * delta
        return cols

    def receivers(self, pos: Arr, steps: Arr) -> HardwareClass:
        out = copy.copy(self)
        out.n_samples = len(pos)
        for name in _FIXED:
            setattr(out, name, getattr(self, name)[..., pos])
        got = self.periodic.mixed(pos, steps, _PERIODIC)
        out.c, out.d2, out.k1, out.k2 = got["c"], got["d2"], got["k1"], got["k2"]
        out.v_max, out.eps, out.filter = got["v_max"], got["eps"], got["filter"]
        out.dt = out.dt * steps
        out.vehicle, out.env = self.vehicle.subset(pos), self.env.take(pos)
        out.obs = TranslationArrays(out.dt, *(got[k] for k in _OBS_GAINS))
        out.red = DifferentiatorArrays(out.dt, got["red_k1"], got["red_k2"])
        out.load_state(self, pos)
        return out

    # ------------------------------------------------------------------------------ control
    def control(self, t: Any, seen: Seen) -> tuple[Arr, Arr, Arr, Arr]:
        """HardwareSOSMC.update on ``seen`` at row time t: (T, tau_x, tau_y, tau_z)."""
        r = self.ref if self.ref is not None else self.traj(t)
        phi, th, psi = seen.euler
        sin, cos = seen.trig.sin, seen.trig.cos
        rows = _rotation(phi, th, psi, sin, cos)
        pos, vel, drag, dist, refs = self._translation(seen, rows, r, sin(psi), cos(psi))
        (phr, phr_d, phr_dd), (thr, thr_d, thr_dd) = refs
        tr, tt, euler_d = self._euler_rates(seen, sin, cos)
        self.first = np.zeros(len(phi), dtype=bool)
        E, ED = np.empty((4, len(phi))), np.empty((4, len(phi)))  # (channel, sample)
        np.subtract(pos[2], r.pos_enu_m[2], out=E[0])
        np.subtract(phi, phr, out=E[1])
        np.subtract(th, thr, out=E[2])
        E[3] = arrays.wrap_pi(psi - r.yaw_rad)
        np.subtract(vel[2], r.vel_enu_m_s[2], out=ED[0])
        np.subtract(euler_d[0], phr_d, out=ED[1])
        np.subtract(euler_d[1], thr_d, out=ED[2])
        np.subtract(euler_d[2], r.yaw_rate_rad_s, out=ED[3])
        c, d2 = self.c, self.d2  # SecondOrderSurface.evaluate (H1-H2)
        rr = E * E + d2
        q = np.float_power(rr, -0.25)
        sigma = ED + c * E * q
        ueq = -c * (0.5 * E * E + d2) * (q / rr) * ED
        sg = sig(sigma, self.eps)  # SuperTwisting.control (H4)
        usw = -self.k1 * sg + self.v_sta
        v = self.vehicle
        cc = py_max(tr[1] * tr[3], self.min_tilt_cos)  # altitude (H3)
        acc_z = r.acc_enu_m_s2[2] - dist[2] + ueq[0] + usw[0]
        thrust_des = v.mass_kg * (v.gravity_m_s2 + acc_z) / cc
        thrust = clamp(thrust_des, self.t_lo, self.t_hi)
        demand = (phr_dd + ueq[1] + usw[1], thr_dd + ueq[2] + usw[2],
                  r.yaw_acc_rad_s2 + ueq[3] + usw[3])
        rates = seen.rates
        cmd, tau_dem, ok = self._torque_command(thrust, tr, rates, euler_d, demand)
        blocked = self._blocked(thrust_des, cmd, tau_dem, tr, tt, demand)
        v_sta = twisting_step(self.v_sta, sg, sigma, self.eps, self.k1, self.k2,
                              self.v_max, self.dt, blocked)
        f = thrust / v.mass_kg  # _acceleration: for the next observer step
        sf, cf, st, ct = tr
        sp, cp = sin(psi), cos(psi)
        acc = np.array((f * (cf * st * cp + sf * sp) + drag[0],
                        f * (cf * st * sp - sf * cp) + drag[1],
                        f * cf * ct - v.gravity_m_s2 + drag[2]))
        wg = arrays.rotor_speed_sum(arrays.inverse(cmd, v))
        new = np.array(cmd)
        if ok.all():
            self.v_sta, self.acc, self.wg, self.last = v_sta, acc, wg, new
            self.phi_ref, self.theta_ref = phr, thr
        else:  # HardwareSOSMC._hold for those samples
            held = self.last
            self.v_sta = np.where(ok, v_sta, self.v_sta)
            self.acc, self.wg = np.where(ok, acc, self.acc), np.where(ok, wg, self.wg)
            self.last = np.where(ok, new, held)
            self.phi_ref, self.theta_ref = np.where(ok, phr, 0.0), np.where(ok, thr, 0.0)
            cmd = tuple(self.last.copy())  # type: ignore[assignment]
        return cmd

    def _translation(self, seen: Seen, rows: Any, r: Any, sp: Arr, cp: Arr) -> tuple[
            Arr, Arr, Arr, Arr, tuple[tuple[Arr, Arr, Arr], tuple[Arr, Arr, Arr]]]:
        """(H13-H16) Observed position and velocity (3, N), the drag, the disturbance fed
        forward and the attitude references of the x-y loop (HardwareSOSMC._translation)."""
        pos_m, vel_m = np.array(seen.pos), np.array(seen.vel)
        obs = self.obs
        obs.step(self.first, pos_m, vel_m, self.acc)
        pos, vel = obs.p, obs.v
        drag = self._drag_acc(vel, rows) if self.any_drag else np.zeros_like(vel)
        dist = self.ff * obs.d + drag
        kd, kp = self.xy_kd, self.xy_kp  # flatmap.desired_tilt on r with acc - dist in x, y
        ax = r.acc_enu_m_s2[0] - dist[0] - kd * (vel[0] - r.vel_enu_m_s[0]) - kp * (
            pos[0] - r.pos_enu_m[0])
        ay = r.acc_enu_m_s2[1] - dist[1] - kd * (vel[1] - r.vel_enu_m_s[1]) - kp * (
            pos[1] - r.pos_enu_m[1])
        az_g = r.acc_enu_m_s2[2] + self.vehicle.gravity_m_s2
        theta_c = arrays.atan2(ax * cp + ay * sp, az_g)
        phi_c = arrays.atan2((ax * sp - ay * cp) * np.cos(theta_c), az_g)
        lim = self.max_tilt
        u = np.array((np.minimum(np.maximum(phi_c, -lim), lim),
                      np.minimum(np.maximum(theta_c, -lim), lim)))
        first = self.first
        if first.any():  # bumpless start: the filters leave from the attitude
            att = np.array(seen.euler[:2])
            if first.all():
                self.fx, self.fv = att, np.zeros_like(u)
            else:
                self.fx, self.fv = np.where(first, att, self.fx), np.where(first, 0.0, self.fv)
        a00, a01, a10, a11, b0, b1, w2, two_zw = self.filter  # CommandFilter.update
        nx = a00 * self.fx + a01 * self.fv + b0 * u
        nv = a10 * self.fx + a11 * self.fv + b1 * u
        self.fx, self.fv = nx, nv
        dd = w2 * (u - nx) - two_zw * nv
        return pos, vel, drag, dist, ((nx[0], nv[0], dd[0]), (nx[1], nv[1], dd[1]))

    def _drag_acc(self, vel: Arr, rows: Any) -> Arr:
        """(H13b) HardwareSOSMC._drag_acc (0 where the sample has no drag model)."""
        v = self.vehicle
        vb = [rows[0][j] * vel[0] + rows[1][j] * vel[1] + rows[2][j] * vel[2] for j in range(3)]
        f = [_axis_drag(v.drag_linear_n_s_m[:, j], v.drag_quadratic_n_s2_m2[:, j], vb[j])
             / v.mass_kg for j in range(3)]
        drag = np.array([rows[i][0] * f[0] + rows[i][1] * f[1] + rows[i][2] * f[2]
                         for i in range(3)])
        return np.where(self.has_drag, drag, 0.0)

    def _euler_rates(self, seen: Seen, sin: Any, cos: Any) -> tuple[
            tuple[Arr, Arr, Arr, Arr], Arr, Arr]:
        """(H9-H11) (sin phi, cos phi, sin theta, cos theta), tan theta and the Euler rates
        (3, N): W omega from the gyro plus the observed kinematic disturbance."""
        phi, th, psi = seen.euler
        P, Q, R = seen.rates
        sf, cf = sin(phi), cos(phi)
        st, ct = sin(th), cos(th)
        ct = np.copysign(py_max(np.abs(ct), 1e-6), ct)
        tt = st / ct
        qs_rc = Q * sf + R * cf
        qc_rs = Q * cf - R * sf
        f = np.array((phi, th, psi))
        u = np.array((P + qs_rc * tt, qc_rs, qs_rc / ct))
        rates = self.red.step(self.first, f, u)
        return (sf, cf, st, ct), tt, rates

    def _torque_command(self, thrust: Arr, tr: tuple[Arr, Arr, Arr, Arr],
                        rates: tuple[Arr, Arr, Arr], euler_d: Arr,
                        demand: tuple[Arr, Arr, Arr]) -> tuple[
            tuple[Arr, Arr, Arr, Arr], tuple[Arr, Arr, Arr], Arr]:
        """(H3, H7-H8) The command inside the motor envelope, the torques demanded and
        whether they were finite (HardwareSOSMC._torque_command)."""
        v = self.vehicle
        sf, cf, _, ct = tr
        (b0, b1, _), omega_dot = _body_acceleration(tr, rates, tuple(euler_d), demand)
        gyro = _gyroscopic(v, rates, self.wg)
        tau_des = _torques(v, rates, omega_dot, self.wg)
        ok = np.isfinite(thrust) & np.isfinite(tau_des[0]) & np.isfinite(tau_des[1]) & (
            np.isfinite(tau_des[2]))
        cmd = self.env.limit(thrust, tau_des)
        cfct = cf * ct
        redo = (cmd[3] != tau_des[2]) & (np.abs(cfct) > 1e-3)
        if redo.any():  # yaw limited (H8): omega'_z at its limit, phi'', theta'' kept
            dR = (cmd[3] - gyro[2]) / v.izz_kg_m2
            b2 = (dR + sf * b1) / cfct
            dP, dQ, _ = _body_rates(tr, (b0, b1, b2))
            again = self.env.limit(thrust, (v.ixx_kg_m2 * dP + gyro[0],
                                            v.iyy_kg_m2 * dQ + gyro[1], tau_des[2]))
            cmd = tuple(np.where(redo, a, b) for a, b in zip(again, cmd,  # type: ignore[assignment]
                                                              strict=True))
        return cmd, tau_des, ok

    def _blocked(self, thrust_des: Arr, cmd: tuple[Arr, Arr, Arr, Arr],
                 tau_dem: tuple[Arr, Arr, Arr], tr: tuple[Arr, Arr, Arr, Arr], tt: Arr,
                 demand: tuple[Arr, Arr, Arr]) -> Arr:
        """(H6) Per channel and sample +1 / -1 where its limit holds the integral that way
        (HardwareSOSMC._anti_windup before the integration)."""
        v = self.vehicle
        sf, cf, _, ct = tr
        blocked = np.empty((4, len(thrust_des)))
        blocked[0] = np.where(thrust_des > self.t_hi, 1.0,
                              np.where(thrust_des < self.t_lo, -1.0, 0.0))
        dx = (cmd[1] - tau_dem[0]) / v.ixx_kg_m2
        dy = (cmd[2] - tau_dem[1]) / v.iyy_kg_m2
        dz = (cmd[3] - tau_dem[2]) / v.izz_kg_m2
        short = (dx + sf * tt * dy + cf * tt * dz, cf * dy - sf * dz, (sf * dy + cf * dz) / ct)
        for i in range(3):
            tol = 1e-3 * np.abs(demand[i]) + 1e-9
            blocked[i + 1] = np.where(short[i] < -tol, 1.0, np.where(short[i] > tol, -1.0, 0.0))
        return blocked
