"""The three sliding-mode controllers of the paper: SOSMC, FOSMC and SOSMC-HGA.

One class, :class:`SlidingModeController`, with the surface per channel and an optional HGA
stage, so that the three differ only where the paper says they do:

* **Altitude** (eqs 26-38): with ``z'' = c_phi c_theta T / m - g`` (errata: exactly what
  differentiating (16) along (14)-(19) gives, i.e. (35)-(37)),
  ``T = m (g + z''_ref + u_eq + u_sw) / (c_phi c_theta)``.
* **Attitude** (eqs 39-45 and the tau_z law): each Euler channel gives a desired second
  derivative ``Psi''_des = Psi''_ref + u_eq + u_sw``; the three are solved together,
  ``omega'_des = W^-1 (Psi''_des - W' omega)``,
  ``tau = J omega'_des + omega x J omega + omega x h``,
  with ``h = I_zzm W_G e_z``: (44)-(45) without their algebraic loop in Q', R' (errata).
* ``u_eq`` holds sigma' = 0 on the surface; ``u_sw = -beta sgn(sigma)`` (eqs 30, 43). For a
  long control period the SOSM regularisation is widened so that the held control stays stable
  (:meth:`SecondOrderSurface.for_period`).
* **HGA** (eq 46): while ``|sigma| <= sigma_d`` the switching term is replaced by its low-pass
  ``K / (T s + 1)``. The filter runs at every step on ``-beta sgn(sigma)`` (so it is warm when the
  band is entered) and is stepped before its output is used.

The Euler rates fed back are those of the state when it carries them (``measured``, e.g. the
simulator's true Psi', which includes a disturbance added to (23)-(24)); otherwise they are
rebuilt from the body rates, ``Psi' = W omega`` (what an IMU and MAVLink give), and a disturbance
added straight to (23)-(24) is not seen by the derivative terms.
The control is evaluated once per step and held (zero-order hold) over the step.
W_G is taken from the previous command's rotor speeds through the nominal allocation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_offboard import allocation
from smc_offboard.control import attitude_solve
from smc_offboard.control.filters import LowPass
from smc_offboard.control.flatmap import PositionLoop
from smc_offboard.control.surfaces import LinearSurface, SecondOrderSurface, Surface, sgn
from smc_offboard.frames import wrap_pi
from smc_offboard.params import (
    FOSMCGains,
    HGAParams,
    PositionLoopParams,
    SOSMCGains,
    SOSMCHGAGains,
    VehicleParams,
)
from smc_offboard.types import Command, ControlStatus, Reference, Vec4, VehicleState

#: The paper's three laws, as named on the command line, in files and in the metrics JSON.
PAPER_CONTROLLERS = ("sosmc", "fosmc", "sosmc_hga")


@dataclass(frozen=True, slots=True)
class _HGA:
    sigma_d: float
    filters: tuple[LowPass, LowPass, LowPass, LowPass]


class SlidingModeController:
    """update(t, state, reference, dt) -> (Command, ControlStatus); no I/O inside."""

    onboard = False  # runs on the companion computer, behind the telemetry link

    def __init__(self, name: str, surfaces: tuple[Surface, ...],
                 beta: Vec4, vehicle: VehicleParams, position_loop: PositionLoopParams,
                 hga: HGAParams | None = None) -> None:
        self.name = name
        self.surfaces = surfaces
        self.beta = beta
        self._neg_beta = tuple(-b for b in beta)  # -beta sgn(sigma) of (30), (43)
        self.vehicle = vehicle
        self.loop = PositionLoop(position_loop, vehicle.gravity_m_s2)
        self.min_tilt_cos = position_loop.min_tilt_cos
        self._hga = None if hga is None else _HGA(hga.sigma_d, tuple(
            LowPass(k, tc) for k, tc in zip(hga.gain.as_tuple(), hga.time_constant_s.as_tuple(),
                                            strict=True)))  # type: ignore[arg-type]
        self._wg = 0.0
        self._dt = -1.0
        self._active: tuple[Surface, ...] = surfaces
        self.reset()

    def reset(self) -> None:
        """Forget filter states; the rotors are assumed at hover."""
        self.loop.reset()
        if self._hga is not None:
            for f in self._hga.filters:
                f.reset()
        self._wg = 0.0  # W_G = 0 at hover: the four rotors turn equally fast

    def update(self, t: float, s: VehicleState, r: Reference, dt: float) -> tuple[
            Command, ControlStatus]:
        v = self.vehicle
        (phr, phr_d, phr_dd), (thr, thr_d, thr_dd) = self.loop.update(s, r, dt)
        phi, th, psi = s.euler_rad
        P, Q, R = s.rates_flu_rad_s
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(th), math.cos(th)
        tt = st / ct
        qs_rc = Q * sf + R * cf
        qc_rs = Q * cf - R * sf
        if s.euler_rates_rad_s is None:
            phi_d, th_d, psi_d = P + qs_rc * tt, qc_rs, qs_rc / ct  # Psi' = W omega, (23)-(25)
        else:
            phi_d, th_d, psi_d = s.euler_rates_rad_s

        e = (s.pos_enu_m[2] - r.pos_enu_m[2], phi - phr, th - thr, wrap_pi(psi - r.yaw_rad))
        ed = (s.vel_enu_m_s[2] - r.vel_enu_m_s[2], phi_d - phr_d, th_d - thr_d,
              psi_d - r.yaw_rate_rad_s)
        hga = self._hga
        if dt != self._dt:
            self._active = tuple(surf.for_period(dt) for surf in self.surfaces)
            self._dt = dt
        # the four channels written out (no per-channel loop: this is the simulator's hot path)
        f0, f1, f2, f3 = self._active
        sg0, ueq0 = f0.evaluate(e[0], ed[0])
        sg1, ueq1, rate1 = f1.evaluate_with_rate(e[1], ed[1])
        sg2, ueq2, rate2 = f2.evaluate_with_rate(e[2], ed[2])
        sg3, ueq3, rate3 = f3.evaluate_with_rate(e[3], ed[3])
        sigma = (sg0, sg1, sg2, sg3)
        ueq = (ueq0, ueq1, ueq2, ueq3)
        nb0, nb1, nb2, nb3 = self._neg_beta
        usw = [nb0 * sgn(sg0), nb1 * sgn(sg1), nb2 * sgn(sg2), nb3 * sgn(sg3)]
        if hga is not None:
            for i in range(4):
                filtered = hga.filters[i].update(usw[i], dt)
                if abs(sigma[i]) <= hga.sigma_d:
                    usw[i] = filtered

        # altitude, eq (37) in its exact form
        cc = max(cf * ct, self.min_tilt_cos)
        thrust = v.mass_kg * (v.gravity_m_s2 + r.acc_enu_m_s2[2] + ueq[0] + usw[0]) / cc

        # attitude: desired Euler accelerations -> body angular acceleration -> torques
        a_phi = phr_dd + ueq[1] + usw[1]
        a_th = thr_dd + ueq[2] + usw[2]
        a_psi = r.yaw_acc_rad_s2 + ueq[3] + usw[3]
        trig = (sf, cf, st, ct)
        _, omega_dot = attitude_solve.body_acceleration(trig, (P, Q, R), (phi_d, th_d, psi_d),
                                                        (a_phi, a_th, a_psi))
        tx, ty, tz = attitude_solve.torques(v, (P, Q, R), omega_dot, self._wg)
        cmd = Command(thrust, (tx, ty, tz))
        # the rate command that puts the Euler channels on their manifolds
        rp = phr_d + rate1
        rt = thr_d + rate2
        ry = r.yaw_rate_rad_s + rate3
        rates_des = attitude_solve.body_rates(trig, (rp, rt, ry))
        self._wg = allocation.rotor_speed_sum(allocation.inverse((thrust, tx, ty, tz), v))
        status = ControlStatus(sigma, e, ed, ueq, tuple(usw),  # type: ignore[arg-type]
                               (phr, thr, r.yaw_rad), rates_des)
        return cmd, status


def make_sliding(name: str, gains: SOSMCGains | FOSMCGains | SOSMCHGAGains,
                 vehicle: VehicleParams, position_loop: PositionLoopParams) -> (
        SlidingModeController):
    """Build ``sosmc``, ``fosmc`` or ``sosmc_hga`` from its gains file's object."""
    beta = gains.beta.as_tuple()
    if name == "fosmc" and isinstance(gains, FOSMCGains):
        linear: tuple[Surface, ...] = tuple(LinearSurface(lam) for lam in gains.lam.as_tuple())
        return SlidingModeController(name, linear, beta, vehicle, position_loop)
    if name in ("sosmc", "sosmc_hga") and isinstance(gains, SOSMCGains | SOSMCHGAGains):
        deltas = (gains.reg_length_m, gains.reg_angle_rad, gains.reg_angle_rad,
                  gains.reg_angle_rad)
        second: tuple[Surface, ...] = tuple(SecondOrderSurface(c, dl) for c, dl in
                                            zip(gains.c.as_tuple(), deltas, strict=True))
        hga = gains.hga if isinstance(gains, SOSMCHGAGains) and name == "sosmc_hga" else None
        return SlidingModeController(name, second, beta, vehicle, position_loop, hga)
    raise ValueError(f"controller {name!r} does not take {type(gains).__name__}")
