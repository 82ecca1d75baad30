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
from collections.abc import Iterable
from typing import NamedTuple, TypeVar

from smc_offboard.control import attitude_solve
from smc_offboard.control.filters import (
    CommandFilter,
    FilterStep,
    LowPass,
    command_filter_step,
    low_pass_step,
)
from smc_offboard.control.flatmap import desired_tilt
from smc_offboard.control.surfaces import (
    LinearSurface,
    SecondOrderSurface,
    Surface,
    sgn,
    surface_terms,
)
from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.params import (
    FOSMCGains,
    HGAParams,
    PositionLoopParams,
    SOSMCGains,
    SOSMCHGAGains,
    VehicleParams,
)
from smc_offboard.core.types import Command, ControlStatus, Reference, Vec3, Vec4, VehicleState
from smc_offboard.model import allocation

_T = TypeVar("_T")

#: The paper's three laws, as named on the command line, in files and in the metrics JSON.
PAPER_CONTROLLERS = ("sosmc", "fosmc", "sosmc_hga")


class SlidingLaw(NamedTuple):
    """The constants of :func:`law_step` for one control period (numbers, tuples and
    attribute holders only, so that :mod:`smc_offboard.sim.compiled` can take it as it is)."""

    linear: tuple[bool, bool, bool, bool]  # per channel: FOSMC's linear surface, else (27)
    c: Vec4  # c of (27), or FOSMC's lambda
    delta: Vec4  # the regularisation of (27) for this period (SecondOrderSurface.for_period)
    neg_beta: Vec4  # -beta of (30), (43)
    hga: bool
    sigma_d: float
    hga_gain: Vec4
    hga_pole: Vec4  # a = exp(-dt / T) of each K / (T s + 1), eq (46)
    filter_step: FilterStep  # the position loop's command filters (both alike)
    vehicle: VehicleParams  # the fields attitude_solve.torques and allocation.inverse read
    loop: PositionLoopParams  # the fields desired_tilt reads, and min_tilt_cos


class LawState(NamedTuple):
    """What :func:`law_step` carries from one control step to the next."""

    started: bool  # the command filters have a state (the first step starts them at rest)
    phi: tuple[float, float]  # the phi_ref filter's (x, x')
    theta: tuple[float, float]
    hga_y: Vec4  # the HGA filters' outputs
    wg: float  # W_G of the last command, through the nominal allocation

    @classmethod
    def initial(cls) -> LawState:
        """Filters not started, HGA at rest, rotors at hover (W_G = 0: four equal speeds)."""
        return cls(False, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0, 0.0, 0.0), 0.0)


def fed_back_rates(measured: Vec3 | None, w_omega: Vec3) -> Vec3:
    """The Euler rates fed back: the measured ones when the state has them, else W omega (a
    function of its own so that numba drops the branch not taken)."""
    if measured is None:
        return w_omega
    return measured


def law_step(law: SlidingLaw, st: LawState, s: VehicleState, r: Reference) -> tuple[
        Command, ControlStatus, LawState]:
    """One control step of SOSMC, FOSMC or SOSMC-HGA (the module's docstring): pure, and
    plain arithmetic on attributes, so that the compiled loop runs this very function."""
    v, loop = law.vehicle, law.loop
    phi_c, theta_c = desired_tilt(loop, v.gravity_m_s2, s, r)
    if st.started:
        phr, phr_d, phr_dd = command_filter_step(law.filter_step, st.phi[0], st.phi[1], phi_c)
        thr, thr_d, thr_dd = command_filter_step(law.filter_step, st.theta[0], st.theta[1],
                                                 theta_c)
    else:  # CommandFilter.update's first step: at rest on its input
        phr, phr_d, phr_dd = phi_c, 0.0, 0.0
        thr, thr_d, thr_dd = theta_c, 0.0, 0.0
    phi, th, psi = s.euler_rad
    P, Q, R = s.rates_flu_rad_s
    sf, cf = math.sin(phi), math.cos(phi)
    st_, ct = math.sin(th), math.cos(th)
    tt = st_ / ct
    qs_rc = Q * sf + R * cf
    qc_rs = Q * cf - R * sf
    phi_d, th_d, psi_d = fed_back_rates(s.euler_rates_rad_s,
                                    (P + qs_rc * tt, qc_rs, qs_rc / ct))  # W omega, (23)-(25)

    e0, e1 = s.pos_enu_m[2] - r.pos_enu_m[2], phi - phr
    e2, e3 = th - thr, wrap_pi(psi - r.yaw_rad)
    ed0, ed1 = s.vel_enu_m_s[2] - r.vel_enu_m_s[2], phi_d - phr_d
    ed2, ed3 = th_d - thr_d, psi_d - r.yaw_rate_rad_s
    # the four channels written out (no per-channel loop: this is the simulator's hot path)
    lin, c, dl = law.linear, law.c, law.delta
    sg0, ueq0, _ = surface_terms(lin[0], c[0], dl[0], e0, ed0)
    sg1, ueq1, rate1 = surface_terms(lin[1], c[1], dl[1], e1, ed1)
    sg2, ueq2, rate2 = surface_terms(lin[2], c[2], dl[2], e2, ed2)
    sg3, ueq3, rate3 = surface_terms(lin[3], c[3], dl[3], e3, ed3)
    nb = law.neg_beta
    usw0, usw1 = nb[0] * sgn(sg0), nb[1] * sgn(sg1)
    usw2, usw3 = nb[2] * sgn(sg2), nb[3] * sgn(sg3)
    hga_y = st.hga_y
    if law.hga:  # eq (46): each filter runs on -beta sgn(sigma); its output inside the band
        a, k = law.hga_pole, law.hga_gain
        hga_y = (low_pass_step(a[0], k[0], hga_y[0], usw0),
                 low_pass_step(a[1], k[1], hga_y[1], usw1),
                 low_pass_step(a[2], k[2], hga_y[2], usw2),
                 low_pass_step(a[3], k[3], hga_y[3], usw3))
        sd = law.sigma_d
        usw0 = hga_y[0] if abs(sg0) <= sd else usw0
        usw1 = hga_y[1] if abs(sg1) <= sd else usw1
        usw2 = hga_y[2] if abs(sg2) <= sd else usw2
        usw3 = hga_y[3] if abs(sg3) <= sd else usw3

    # altitude, eq (37) in its exact form
    cc = max(cf * ct, loop.min_tilt_cos)
    thrust = v.mass_kg * (v.gravity_m_s2 + r.acc_enu_m_s2[2] + ueq0 + usw0) / cc

    # attitude: desired Euler accelerations -> body angular acceleration -> torques
    a_phi = phr_dd + ueq1 + usw1
    a_th = thr_dd + ueq2 + usw2
    a_psi = r.yaw_acc_rad_s2 + ueq3 + usw3
    trig = (sf, cf, st_, ct)
    _, omega_dot = attitude_solve.body_acceleration(trig, (P, Q, R), (phi_d, th_d, psi_d),
                                                    (a_phi, a_th, a_psi))
    tx, ty, tz = attitude_solve.torques(v, (P, Q, R), omega_dot, st.wg)
    # the rate command that puts the Euler channels on their manifolds
    rates_des = attitude_solve.body_rates(trig, (phr_d + rate1, thr_d + rate2,
                                                 r.yaw_rate_rad_s + rate3))
    wg = allocation.rotor_speed_sum(allocation.inverse((thrust, tx, ty, tz), v))
    status = ControlStatus((sg0, sg1, sg2, sg3), (e0, e1, e2, e3), (ed0, ed1, ed2, ed3),
                           (ueq0, ueq1, ueq2, ueq3), (usw0, usw1, usw2, usw3),
                           (phr, thr, r.yaw_rad), rates_des)
    return (Command(thrust, (tx, ty, tz)), status,
            LawState(True, (phr, phr_d), (thr, thr_d), hga_y, wg))


def _four(values: Iterable[_T]) -> tuple[_T, _T, _T, _T]:
    """Four per-channel values (z, phi, theta, psi) as a tuple of four."""
    a, b, c, d = values
    return a, b, c, d


class SlidingModeController:
    """update(t, state, reference, dt) -> (Command, ControlStatus); no I/O inside
    (:func:`law_step` with this controller's :class:`SlidingLaw` and :class:`LawState`)."""

    onboard = False  # runs on the companion computer, behind the telemetry link

    def __init__(self, name: str, surfaces: tuple[Surface, ...],
                 beta: Vec4, vehicle: VehicleParams, position_loop: PositionLoopParams,
                 hga: HGAParams | None = None) -> None:
        self.name = name
        self.beta = beta
        self.vehicle = vehicle
        self.position_loop = position_loop
        self.hga = hga
        self._filter = CommandFilter(position_loop.filter_omega_rad_s, position_loop.filter_zeta)
        self._hga_filters = None if hga is None else tuple(
            LowPass(k, tc) for k, tc in zip(hga.gain.as_tuple(), hga.time_constant_s.as_tuple(),
                                            strict=True))
        self.surfaces = surfaces
        self.state = LawState.initial()

    @property
    def surfaces(self) -> tuple[Surface, ...]:
        """The four channels' surfaces (z, phi, theta, psi); setting them takes effect at the
        next update."""
        return self._surfaces

    @surfaces.setter
    def surfaces(self, value: tuple[Surface, ...]) -> None:
        self._surfaces = value
        self._dt = -1.0

    def reset(self) -> None:
        """Forget filter states; the rotors are assumed at hover."""
        self.state = LawState.initial()

    def law_for(self, dt: float) -> SlidingLaw:
        """The constants of :func:`law_step` for a control held over ``dt``."""
        active = tuple(surf.for_period(dt) for surf in self._surfaces)
        hga = self.hga
        poles = (0.0, 0.0, 0.0, 0.0) if self._hga_filters is None else _four(
            f.pole(dt) for f in self._hga_filters)
        return SlidingLaw(
            _four(isinstance(a, LinearSurface) for a in active),
            _four(a.lam if isinstance(a, LinearSurface) else a.c for a in active),
            _four(0.0 if isinstance(a, LinearSurface) else a.delta for a in active),
            _four(-b for b in self.beta), hga is not None, 0.0 if hga is None else hga.sigma_d,
            (0.0, 0.0, 0.0, 0.0) if hga is None else hga.gain.as_tuple(), poles,
            self._filter.step_coefficients(dt), self.vehicle, self.position_loop)

    def update(self, t: float, s: VehicleState, r: Reference, dt: float) -> tuple[
            Command, ControlStatus]:
        if dt != self._dt:
            self._law = self.law_for(dt)
            self._dt = dt
        cmd, status, self.state = law_step(self._law, self.state, s, r)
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
