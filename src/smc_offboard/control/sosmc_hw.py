"""``sosmc_hw``: the paper's second-order sliding surfaces with a continuous, saturation-aware
super-twisting reaching law, a robust Euler-rate observer and a translational observer: the
SOSMC of eqs (26)-(45) made to fly real motors (0 <= Omega_i^2 <= Omega_max^2) behind a MAVLink
link, at any control period from 1 ms to 20 ms (``dt`` is given per call).

Channels i = z, phi, theta, psi, as in :mod:`.sliding`; e_i = y_i - y_i,ref.

Surfaces and equivalent control (the paper's, unchanged)
  (H1) sigma_i = e_i' + c_i sig(e_i),  sig(e) = e (e^2 + delta^2)^(-1/4)  [(27), (40); errata]
  (H2) on sigma_i = 0 the error obeys e' = -c sig(e): e reaches 0 in finite time (2 sqrt|e0|/c
       for delta = 0) with |e''| = c^2 sig(e) sig'(e) <= 0.54 c^2. c is chosen so that this
       deceleration fits the actuator (``params/gains/sosmc_hw.yaml``); the paper's c_z = 17
       asks 144 m/s^2 of a 0..49 N, 1.32 kg vehicle, which is why its thrust is bang-bang.
  (H3) e_i''_des = e_i''_eq + u_i,  e''_eq = -c sig'(e) e'  [(34), (41)];
       T = m (g + z''_ref + e_z''_des) / (c_phi c_theta)  [(37), exact form of the errata];
       omega'_des = W^-1 (Psi''_des - W' omega), tau = J omega'_des + omega x J omega
       + omega x h  [(44)-(45) and the tau_z law solved jointly, errata].

Reaching law: super-twisting, continuous (u is sig of sigma plus an integral)
  (H4) u_i = -k1 sig_eps(sigma_i) + v_i,   sig_eps(s) = s (s^2 + eps^2)^(-1/4)
  (H5) v_i' = -k2 sgn_eps(sigma_i),        sgn_eps(s) = s (s^2 + eps^2)^(-1/2)
       k1 = 1.5 sqrt(L), k2 = 1.1 L, L >= |d'| of the disturbance d in sigma' = u + d.
       With eps = 0 this is Levant's super-twisting algorithm (Levant 1993; gains of Levant
       1998), whose stability for exactly k1 = 1.5 sqrt L, k2 = 1.1 L is proved by Seeber &
       Horn (2017); sigma = sigma' = 0 is reached in finite time for every Lipschitz matched
       disturbance, with the strict quadratic Lyapunov function V = zeta^T P zeta, zeta =
       (sig(sigma), v + d), of Moreno & Osorio (2012) giving a bound on that time (Shtessel,
       Edwards, Fridman & Levant 2014, ch. 4). d3 (a 1 m/s^2 step, a transient for the
       integral) and d4 = 2.5 sin 3t (|d'| <= 23.7 rad/s^3 in Psi'') are such disturbances.
       Why super-twisting: it needs only sigma (relative degree one, as the paper's surfaces
       give), not sigma', so no second differentiation of a noisy attitude (unlike twisting,
       continuous twisting or quasi-continuous laws), and its control is continuous in time,
       unlike -beta sgn(sigma) of (30)/(43) or HGA's (46), which stays discontinuous outside
       its band. Explicit Euler, evaluated once per call and held (as :mod:`.sliding`).
  (H6) |v_i| <= V_i; v_i is not integrated (a) when the command of the channel is at a limit
       (thrust range, torque envelope: the shortfall W J^-1 (tau - tau_des) of H7-H8) in the
       direction v would push, the conditional-integration form of the anti-windup of the
       conditioned super-twisting controller (Seeber & Andritsch 2025) and of the saturated
       STA (Castillo, Steinberger, Fridman, Moreno & Horn), and (b) while k1 |sig(sigma)| > V
       (reaching: the proportional term alone exceeds any disturbance v may hold, so v would
       only wind up).

Actuator envelope (the "+" mixer of :mod:`smc_offboard.model.mixer`, A^-1 of eq 5)
  (H7) T in [f_lo T_max, f_hi T_max], T_max = 4 b Omega_max^2. With c_T = T / 4b and
       room = min(c_T, Omega_max^2 - c_T): |tau_x|, |tau_y| <= (1 - rho_yaw) 2 b l room.
  (H8) yaw last: tau_z / 4d in [max(a + c_T - Omega_max^2, q - c_T), min(c_T - a,
       Omega_max^2 - c_T - q)], a = |tau_x| / 2bl, q = |tau_y| / 2bl. Roll and pitch first,
       then yaw, the priority of PX4's mixer: inside this set A^-1 u is in [0, Omega_max^2]
       and the mixer never desaturates. When yaw is limited omega'_z is held at its limit and
       phi'', theta'' are solved for omega'_x, omega'_y, so that the yaw shortfall is not
       spread into roll and pitch by W^-1.

Euler rates: gyro plus a robust exact differentiator of the kinematic disturbance
  (H9) Psi' = W omega + delta: d4 added to (23)-(24) is delta, seen only in the attitude
       (errata). Per angle, Levant's robust exact differentiator with the known input
       u = (W omega)_i (the second-order sliding-mode observer of Davila, Fridman & Levant
       2005): x' = u + z - k1 |x - f|^(1/2) sgn(x - f), z' = -k2 sgn(x - f); z -> delta_i in
       finite time when |delta'| <= L; the estimate is Psi_i' = u + z.
  (H10) k1 = 1.5 sqrt L, k2 = 1.1 L (Levant 1998, 2003).
  (H11) Implicit Euler (Acary & Brogliato 2010; Brogliato & Polyakov 2021), closed form with
       w = x_k + h ((u_k + u_k+1)/2 + z_k) - f_k+1: if |w| <= h^2 k2, then x_k+1 = f_k+1,
       z_k+1 = z_k - w/h; else x_k+1 = f_k+1 + sgn(w) r^2 with r = (-h k1 + sqrt(h^2 k1^2 +
       4 (|w| - h^2 k2))) / 2 and z_k+1 = z_k - h k2 sgn(w). Stable for every h (the explicit
       form's chattering grows with h), exact on a noise-free signal once converged. With
       attitude noise eps_f its error is O(sqrt(L eps_f)), against eps_f sqrt 2 / h for the
       backward difference (``smc_offboard.sim.estimation``) that the paper's laws use.

Delay floor of the near-zero gains (one rule for both regularisations)
  (H12) h* = max(dt, (dt/2 + tau_d) / rho): delta_i >= (c_i h*)^2 and eps_i >= (k1 h*)^2, so
       that the linear slopes of sig(e) and sig_eps(sigma) near 0 are at most 1/h*; tau_d is
       the loop delay beyond the hold (estimate lag, link, motors). For delta this is
       :meth:`SecondOrderSurface.for_period` at h* instead of dt. With both slopes a, the
       loop a(2s + a)/s^2 e^(-s tau) crosses over at 2.06 a; rho = 0.3 keeps ~30 deg of phase
       margin after the integral's. Outside these layers the laws are H1, H4-H5 unchanged.

Translational observer (EKF estimate noise, and the disturbance seen in the acceleration)
  (H13) per ENU axis, p' = v, v' = a + d, d' = 0, a = (T/m) R e_z - g e_z of the command held:
       p- = p + h v + h^2/2 (a + d), v- = v + h (a + d);
  (H14) v = v- + k_v (v_m - v-), d = d + k_d (v_m - v-), k_v = 1 - q^2, k_d = (1 - q)^2 / h,
       q = exp(-w_v h): the (v, d) error has a double pole at q for every h;
  (H13b) with ``drag_model``, a includes the vehicle file's drag R D(R^T v) / m (the plant's
       eqs 17-19), and the loops below ask the thrust for -D / m on top (the drag is then fed
       forward, and d holds only what the file does not know);
  (H15) p = p- + k_p (p_m - p-), k_p = 1 - exp(-w_p h).
  (H15b) the measured velocity's slow bias: v_m = v + b, innovation v_m - b - v-, and
       b = b - k_b h (p_m - p-), k_b = w_b^2: with (H15) the position error obeys
       e'' + w_p e' + w_b^2 e = 0 (critically damped at w_b = w_p / 2), so below ~w_b the
       velocity is the estimated position's derivative. An EKF whose velocity disagrees with
       its own position (PX4 SIH: 0.15-0.4 m/s, 2-6 s; ArduCopter SITL: a constant -2 cm/s)
       otherwise holds the x-y loop off: for a constant b the observed position runs b / w_p
       ahead and kp (e + b / w_p) = -kd b, e = -b (kd / kp + 1 / w_p); a slow b passes as
       about (s + kd) / (s^2 + kd s + kp), which was 87-89 % of the x-y error flown on the
       real PX4 SIH.
  (H16) x-y: a_xy = p''_ref - kd (v - v_ref) - kp (p - p_ref) - d_xy on the observed state,
       then the flat map and command filter of :mod:`.flatmap` (phi_ref, theta_ref and their
       derivatives), the filter started at the measured attitude (bumpless). z uses the
       observed p_z, v_z in H1; its d_z is left to the super-twisting integral.
  (H17) rate output: omega_des = W^-1 (Psi'_ref - c sig(e) - delta_hat), the manifold rates
       of H1 less the kinematic disturbance delta_hat = z of H9: the body rates that make
       Psi' = W omega + delta follow the manifold. A rate loop behind the link (PX4 1.14+)
       then rejects the mismatched part of d4 too; its matched part (in omega') is the rate
       loop's own to reject. (On ArduCopter the offboard cancels its angle loop first,
       :mod:`smc_offboard.autopilots.ardupilot_target`; where it cannot, H19.)
  (H18) attitude output: (phi_ref, theta_ref, psi_ref) with the Euler-rate feed-forward
       Psi'_ff = Psi'_ref - delta_hat, carried as the autopilot takes it
       (:func:`smc_offboard.offboard.outputs.attitude_feedforward`): the autopilot's attitude
       loop then turns the vehicle at Psi'_ref less the disturbance, and its own feedback
       K e acts on the remaining error only.
  (H19) rate output behind an autopilot's rate loop tuned for an attitude P of k_i (1/s):
       delta_i >= (c_i / k_i)^2 (:meth:`HardwareSOSMC.follow_rate_loop`), so that the
       manifold rates ask no more of the rate loop than its own attitude loop would. An
       autopilot that integrates the rates into its own attitude target and pulls the vehicle
       back onto it (ArduCopter, angle P k), where the offboard cannot cancel that loop (its
       gains not read), answers delta itself, with an error of delta / (s + k); delta_hat
       subtracted as well would add to that (about 0.8 delta at 3 rad/s, against 0.55 delta
       without it), so there it is left out.

What it is not: the estimate's own slow error (EKF bias) passes to the true position one to
one, as for any controller that trusts the estimate.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

from smc_offboard.control import attitude_solve
from smc_offboard.control.filters import FilterStep, command_filter_step
from smc_offboard.control.flatmap import PositionLoop, desired_tilt
from smc_offboard.control.observers import (
    PER_DT_CACHE,
    AxisGains,
    RedState,
    RobustDifferentiator,
    TranslationObserver,
    TranslationState,
    red_step,
    translation_step,
)
from smc_offboard.control.saturation import clamp, limit_command
from smc_offboard.control.super_twisting import SuperTwisting, sta_control, sta_integrate
from smc_offboard.control.surfaces import SecondOrderSurface, sig_half, surface_terms
from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.params import PositionLoopParams, SOSMCHWGains, VehicleParams
from smc_offboard.core.types import Command, ControlStatus, Reference, Vec3, Vec4, VehicleState
from smc_offboard.model import allocation, dynamics

Trig = tuple[float, float, float, float]  # sin phi, cos phi, sin theta, cos theta
Flags = tuple[bool, bool, bool, bool]


class HWLaw(NamedTuple):
    """The constants of :func:`hw_step` for every control period (numbers, tuples and attribute
    holders only, so that :mod:`smc_offboard.sim.compiled` takes it as it is)."""

    vehicle: VehicleParams  # the fields attitude_solve, allocation and limit_command read
    drag_lin: Vec3  # the vehicle file's drag (H13b), used when ``drag``
    drag_quad: Vec3
    drag: bool
    loop: PositionLoopParams  # the fields desired_tilt reads (the law's x-y gains)
    min_tilt_cos: float
    k1: Vec4  # super-twisting (H4-H6)
    k2: Vec4
    v_max: Vec4
    red_k1: Vec3  # robust differentiators (H10)
    red_k2: Vec3
    red_periodic: tuple[bool, bool, bool]
    bias_gain: float  # translational observer (H15b), its disturbance bound
    dist_max: float
    ff: Vec3  # the observed disturbance fed forward (H16)
    t_lo: float  # thrust range (H7)
    t_hi: float
    yaw_reserve: float
    rates_less_delta: float  # H17's delta_hat in the rate output (0: left out, H19)


class HWPeriod(NamedTuple):
    """The constants of :func:`hw_step` for one control period dt (H12, H14-H15, filters)."""

    c: Vec4
    delta: Vec4
    eps: Vec4
    obs: AxisGains
    filter_step: FilterStep


class HWState(NamedTuple):
    """What :func:`hw_step` carries from one control step to the next."""

    fresh: bool  # the attitude references start from the measured attitude (bumpless)
    phi: tuple[float, float]  # the phi_ref command filter's (x, x')
    theta: tuple[float, float]
    sta_v: Vec4  # the super-twisting integrals
    red: tuple[RedState, RedState, RedState]
    obs: TranslationState
    acc: Vec3  # known acceleration of the command held
    wg: float  # W_G of the last command, through the nominal allocation
    last: Command
    limited: Flags  # channels whose command was limited at the last update
    euler_rate_ff: Vec3  # (H18) the Euler-rate feed-forward of the attitude output


def _finite3(a: Vec3) -> bool:
    return math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])


def _hold_status(r: Reference) -> ControlStatus:
    """The status of a held command (an input that is not finite)."""
    z4 = (0.0, 0.0, 0.0, 0.0)
    return ControlStatus(z4, z4, z4, z4, z4, (0.0, 0.0, r.yaw_rad), (0.0, 0.0, 0.0))


def _drag_acc(law: HWLaw, vel: Vec3, euler: Vec3) -> Vec3:
    """(H13b) The vehicle file's drag as a world acceleration at velocity ``vel``: R D(R^T v)
    / m, D per body axis -(k_lin + k_quad |v_b|) v_b (the plant's eqs 17-19)."""
    m = law.vehicle.mass_kg
    rows = dynamics.rotation(euler[0], euler[1], euler[2])
    vb0 = rows[0][0] * vel[0] + rows[1][0] * vel[1] + rows[2][0] * vel[2]
    vb1 = rows[0][1] * vel[0] + rows[1][1] * vel[1] + rows[2][1] * vel[2]
    vb2 = rows[0][2] * vel[0] + rows[1][2] * vel[1] + rows[2][2] * vel[2]
    kl, kq = law.drag_lin, law.drag_quad
    f0 = dynamics.axis_drag(kl[0], kq[0], vb0) / m
    f1 = dynamics.axis_drag(kl[1], kq[1], vb1) / m
    f2 = dynamics.axis_drag(kl[2], kq[2], vb2) / m
    return (rows[0][0] * f0 + rows[0][1] * f1 + rows[0][2] * f2,
            rows[1][0] * f0 + rows[1][1] * f1 + rows[1][2] * f2,
            rows[2][0] * f0 + rows[2][1] * f1 + rows[2][2] * f2)


def _translation(law: HWLaw, per: HWPeriod, st: HWState, s: VehicleState, r: Reference,
                 dt: float) -> tuple[TranslationState, Vec3, Vec3, Vec3, Vec3,
                                     tuple[float, float, float], tuple[float, float, float]]:
    """(H13-H16) The observer's next state, the observed position and velocity, the drag, the
    disturbance fed forward and the attitude references (phi, theta: value, rate,
    acceleration) of the x-y loop, the command filters started at the attitude (bumpless)."""
    obs, pos, vel = translation_step(per.obs, law.bias_gain, law.dist_max, st.obs,
                                     s.pos_enu_m, s.vel_enu_m_s, st.acc, dt)
    phi, th, _ = s.euler_rad
    drag = _drag_acc(law, vel, s.euler_rad) if law.drag else (0.0, 0.0, 0.0)
    ff, d_obs = law.ff, obs.d
    dist = (ff[0] * d_obs[0] + drag[0], ff[1] * d_obs[1] + drag[1], ff[2] * d_obs[2] + drag[2])
    acc_ref = r.acc_enu_m_s2
    r_xy = Reference(r.pos_enu_m, r.vel_enu_m_s, (acc_ref[0] - dist[0], acc_ref[1] - dist[1],
                                                 acc_ref[2]), r.yaw_rad, r.yaw_rate_rad_s,
                     r.yaw_acc_rad_s2)
    fphi, fth = ((phi, 0.0), (th, 0.0)) if st.fresh else (st.phi, st.theta)
    phi_c, theta_c = desired_tilt(law.loop, law.vehicle.gravity_m_s2, VehicleState(
        s.t_s, pos, vel, s.euler_rad, s.rates_flu_rad_s, s.euler_rates_rad_s), r_xy)
    k = per.filter_step
    return (obs, pos, vel, drag, dist, command_filter_step(k, fphi[0], fphi[1], phi_c),
            command_filter_step(k, fth[0], fth[1], theta_c))


def _euler_rates(law: HWLaw, red: tuple[RedState, RedState, RedState], s: VehicleState,
                 dt: float) -> tuple[Trig, float, Vec3, tuple[RedState, RedState, RedState]]:
    """(H9-H11) (sin phi, cos phi, sin theta, cos theta), tan theta and the Euler rates:
    W omega from the gyro plus the observed kinematic disturbance; the observers' states."""
    phi, th, psi = s.euler_rad
    P, Q, R = s.rates_flu_rad_s
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(th), math.cos(th)
    ct = math.copysign(max(abs(ct), 1e-6), ct)
    tt = st / ct
    qs_rc = Q * sf + R * cf
    qc_rs = Q * cf - R * sf
    k1, k2, per = law.red_k1, law.red_k2, law.red_periodic
    r0, d0 = red_step(k1[0], k2[0], per[0], red[0], phi, P + qs_rc * tt, dt)
    r1, d1 = red_step(k1[1], k2[1], per[1], red[1], th, qc_rs, dt)
    r2, d2 = red_step(k1[2], k2[2], per[2], red[2], psi, qs_rc / ct, dt)
    return (sf, cf, st, ct), tt, (d0, d1, d2), (r0, r1, r2)


def _torque_command(law: HWLaw, thrust: float, trig: Trig, rates: Vec3, euler_d: Vec3,
                    demand: Vec3, wg: float) -> tuple[bool, Command, Vec3]:
    """(H3, H7-H8) (finite, the command inside the motor envelope for the demanded Euler
    accelerations, the torques demanded); not finite: the demanded torques are not."""
    v = law.vehicle
    sf, cf, _, ct = trig
    (b0, b1, _), omega_dot = attitude_solve.body_acceleration(trig, rates, euler_d, demand)
    gyro = attitude_solve.gyroscopic(v, rates, wg)
    tau_des = attitude_solve.torques(v, rates, omega_dot, wg)
    if not (math.isfinite(thrust) and _finite3(tau_des)):
        return False, Command(thrust, tau_des), tau_des
    tau_dem = tau_des
    cmd = limit_command(thrust, tau_des, v, law.yaw_reserve)
    tz = cmd.torque_flu_nm[2]
    if tz != tau_des[2] and abs(cf * ct) > 1e-3:
        # yaw limited (H8): keep omega'_z at its limit and solve phi'', theta'' for
        # omega'_x, omega'_y, so that the yaw shortfall stays in the psi channel
        dR = (tz - gyro[2]) / v.izz_kg_m2
        b2 = (dR + sf * b1) / (cf * ct)
        dP, dQ, _ = attitude_solve.body_rates(trig, (b0, b1, b2))
        tau_des = (v.ixx_kg_m2 * dP + gyro[0], v.iyy_kg_m2 * dQ + gyro[1], tau_des[2])
        cmd = limit_command(thrust, tau_des, v, law.yaw_reserve)
    return True, cmd, tau_dem


def _blocked(sign_short: float, demand: float) -> float:
    """A channel is held when it lost a share of its own demand (H6): +1, -1 or 0."""
    tol = 1e-3 * abs(demand) + 1e-9
    return 1.0 if sign_short < -tol else (-1.0 if sign_short > tol else 0.0)


def _anti_windup(law: HWLaw, per: HWPeriod, v4: Vec4, thrust_des: float, cmd: Command,
                 tau_dem: Vec3, trig: Trig, tt: float, demand: Vec3, sigma: Vec4,
                 dt: float) -> tuple[Vec4, Flags]:
    """(H6) Each super-twisting integral after the step unless its limit holds it that way;
    which channels were held."""
    v = law.vehicle
    sf, cf, _, ct = trig
    bz = 1.0 if thrust_des > law.t_hi else (-1.0 if thrust_des < law.t_lo else 0.0)
    # Euler-acceleration shortfall W J^-1 (tau - tau_demanded) of the limited torques
    dx = (cmd.torque_flu_nm[0] - tau_dem[0]) / v.ixx_kg_m2
    dy = (cmd.torque_flu_nm[1] - tau_dem[1]) / v.iyy_kg_m2
    dz = (cmd.torque_flu_nm[2] - tau_dem[2]) / v.izz_kg_m2
    b1 = _blocked(dx + sf * tt * dy + cf * tt * dz, demand[0])
    b2 = _blocked(cf * dy - sf * dz, demand[1])
    b3 = _blocked((sf * dy + cf * dz) / ct, demand[2])
    k1, k2, vm, eps = law.k1, law.k2, law.v_max, per.eps
    out = (sta_integrate(k1[0], k2[0], vm[0], v4[0], sigma[0], eps[0], dt, bz),
           sta_integrate(k1[1], k2[1], vm[1], v4[1], sigma[1], eps[1], dt, b1),
           sta_integrate(k1[2], k2[2], vm[2], v4[2], sigma[2], eps[2], dt, b2),
           sta_integrate(k1[3], k2[3], vm[3], v4[3], sigma[3], eps[3], dt, b3))
    return out, (bz != 0.0, b1 != 0.0, b2 != 0.0, b3 != 0.0)


def _rate_output(law: HWLaw, per: HWPeriod, trig: Trig, e: Vec4, phr_d: float, thr_d: float,
                 r: Reference, z: Vec3) -> tuple[Vec3, Vec3]:
    """(H17) The manifold rates less the observed kinematic disturbance ``z``, as body rates;
    (H18) the attitude output's Euler-rate feed-forward."""
    kd, c, dl = law.rates_less_delta, per.c, per.delta
    rp = phr_d + -c[1] * sig_half(e[1], dl[1]) - kd * z[0]
    rt = thr_d + -c[2] * sig_half(e[2], dl[2]) - kd * z[1]
    ry = r.yaw_rate_rad_s + -c[3] * sig_half(e[3], dl[3]) - kd * z[2]
    ff = (phr_d - z[0], thr_d - z[1], r.yaw_rate_rad_s - z[2])
    return attitude_solve.body_rates(trig, (rp, rt, ry)), ff


def _acceleration(law: HWLaw, cmd: Command, trig: Trig, psi: float, drag: Vec3) -> Vec3:
    """The acceleration ``cmd`` gives at this attitude, for the next observer step."""
    v = law.vehicle
    sf, cf, st, ct = trig
    sp, cp = math.sin(psi), math.cos(psi)
    f = cmd.thrust_n / v.mass_kg
    return (f * (cf * st * cp + sf * sp) + drag[0], f * (cf * st * sp - sf * cp)
            + drag[1], f * cf * ct - v.gravity_m_s2 + drag[2])


def _surfaces(law: HWLaw, per: HWPeriod, v4: Vec4, e: Vec4, ed: Vec4) -> tuple[
        Vec4, Vec4, Vec4]:
    """(H1)-(H2), (H4): sigma, e''_eq and the super-twisting control of the four channels."""
    c, dl, eps, k1 = per.c, per.delta, per.eps, law.k1
    s0, q0, _ = surface_terms(False, c[0], dl[0], e[0], ed[0])
    s1, q1, _ = surface_terms(False, c[1], dl[1], e[1], ed[1])
    s2, q2, _ = surface_terms(False, c[2], dl[2], e[2], ed[2])
    s3, q3, _ = surface_terms(False, c[3], dl[3], e[3], ed[3])
    return ((s0, s1, s2, s3), (q0, q1, q2, q3),
            (sta_control(k1[0], v4[0], s0, eps[0]), sta_control(k1[1], v4[1], s1, eps[1]),
             sta_control(k1[2], v4[2], s2, eps[2]), sta_control(k1[3], v4[3], s3, eps[3])))


def inputs_finite(s: VehicleState, dt: float) -> bool:
    """A control step can be taken: dt > 0 and the state finite (else the command is held)."""
    return (dt > 0.0 and math.isfinite(dt) and _finite3(s.pos_enu_m) and _finite3(s.vel_enu_m_s)
            and _finite3(s.euler_rad) and _finite3(s.rates_flu_rad_s))


def hw_step(law: HWLaw, per: HWPeriod, st: HWState, s: VehicleState, r: Reference,
            dt: float) -> tuple[Command, ControlStatus, HWState]:
    """One control step of ``sosmc_hw`` (H1-H18) with the constants ``per`` of ``dt``: pure, and
    plain arithmetic on attributes, so that the compiled loop runs this very function."""
    if not inputs_finite(s, dt):
        return st.last, _hold_status(r), st  # the wrapper should reject these; never let one in
    v = law.vehicle
    obs, pos, vel, drag, dist, (phr, phr_d, phr_dd), (thr, thr_d, thr_dd) = _translation(
        law, per, st, s, r, dt)
    fphi, fth = (phr, phr_d), (thr, thr_d)
    phi, th, psi = s.euler_rad
    trig, tt, euler_d, red = _euler_rates(law, st.red, s, dt)
    phi_d, th_d, psi_d = euler_d
    e = (pos[2] - r.pos_enu_m[2], phi - phr, th - thr, wrap_pi(psi - r.yaw_rad))
    ed = (vel[2] - r.vel_enu_m_s[2], phi_d - phr_d, th_d - thr_d, psi_d - r.yaw_rate_rad_s)
    sigma, ueq, usw = _surfaces(law, per, st.sta_v, e, ed)
    # altitude (H3): T = m (g + z''_ref + u_eq + u_sta) / (c_phi c_theta), in its range
    cc = max(trig[1] * trig[3], law.min_tilt_cos)
    acc_z = r.acc_enu_m_s2[2] - dist[2] + ueq[0] + usw[0]
    thrust_des = v.mass_kg * (v.gravity_m_s2 + acc_z) / cc
    thrust = clamp(thrust_des, law.t_lo, law.t_hi)
    # attitude (H3): desired Euler accelerations -> omega' -> tau (errata: joint solve)
    demand = (phr_dd + ueq[1] + usw[1], thr_dd + ueq[2] + usw[2],
              r.yaw_acc_rad_s2 + ueq[3] + usw[3])
    ok, cmd, tau_dem = _torque_command(law, thrust, trig, s.rates_flu_rad_s, euler_d, demand,
                                       st.wg)
    if not ok:  # the observers and filters have moved, the integrals and the command not
        return st.last, _hold_status(r), HWState(
            False, fphi, fth, st.sta_v, red, obs, st.acc, st.wg, st.last, st.limited,
            st.euler_rate_ff)
    sta_v, limited = _anti_windup(law, per, st.sta_v, thrust_des, cmd, tau_dem, trig, tt,
                                  demand, sigma, dt)
    rates_des, rate_ff = _rate_output(law, per, trig, e, phr_d, thr_d, r,
                                      (red[0].z, red[1].z, red[2].z))
    acc = _acceleration(law, cmd, trig, psi, drag)
    tq = cmd.torque_flu_nm
    wg = allocation.rotor_speed_sum(allocation.inverse((cmd.thrust_n, tq[0], tq[1], tq[2]), v))
    status = ControlStatus(sigma, e, ed, ueq, usw, (phr, thr, r.yaw_rad), rates_des)
    return cmd, status, HWState(False, fphi, fth, sta_v, red, obs, acc, wg, cmd, limited,
                                rate_ff)


#: the surfaces, boundary layers and step constants of one control period (:meth:`_retune`)
_Tuned = tuple[tuple[SecondOrderSurface, ...], tuple[float, float, float, float], HWPeriod]


class HardwareSOSMC:
    """update(t, state, reference, dt) -> (Command, ControlStatus); no I/O inside
    (:func:`hw_step` on the state its parts hold: the super-twisting channels, the
    observers, the position loop's filters)."""

    name = "sosmc_hw"
    onboard = False  # runs on the companion computer, behind the telemetry link

    def __init__(self, gains: SOSMCHWGains, vehicle: VehicleParams,
                 position_loop: PositionLoopParams) -> None:
        g = gains
        self.gains = g
        self.vehicle = vehicle
        self.loop = PositionLoop(dataclasses.replace(
            position_loop, kp_xy_1_s2=g.xy_kp_1_s2, kd_xy_1_s=g.xy_kd_1_s), vehicle.gravity_m_s2)
        self.min_tilt_cos = position_loop.min_tilt_cos
        deltas = (g.reg_length_m, g.reg_angle_rad, g.reg_angle_rad, g.reg_angle_rad)
        self.surfaces = tuple(SecondOrderSurface(c, dl) for c, dl in
                              zip(g.c.as_tuple(), deltas, strict=True))
        layers = (g.layer_z_m_s, g.layer_angle_rad_s, g.layer_angle_rad_s, g.layer_angle_rad_s)
        self.sta = tuple(SuperTwisting(lip, g.k1_factor, g.k2_factor, lay, vm) for lip, lay, vm in
                         zip(g.lipschitz.as_tuple(), layers, g.v_max.as_tuple(), strict=True))
        self.observers = tuple(RobustDifferentiator(g.observer_lipschitz_rad_s3,
                                                    periodic=(i == 2)) for i in range(3))
        self.observer = TranslationObserver(g.obs_pos_bw_rad_s, g.obs_vel_bw_rad_s,
                                            g.obs_dist_max_m_s2, g.obs_vel_bias_bw_rad_s)
        self._drag = g.drag_model and any((*vehicle.drag_linear_n_s_m,
                                            *vehicle.drag_quadratic_n_s2_m2))
        t_max = vehicle.max_thrust_n
        self.thrust_range = (g.thrust_min_frac * t_max, g.thrust_max_frac * t_max)
        self._dt = -1.0
        self._slope_max = (math.inf, math.inf, math.inf)
        self._rates_less_delta = 1.0  # H17's delta_hat in the rate output (0: left out, H19)
        self._active = self.surfaces
        self._eps = (0.0, 0.0, 0.0, 0.0)
        self._period: HWPeriod | None = None
        #: (surfaces, layers, step constants) of :meth:`_retune` per dt
        self._tuned: dict[float, _Tuned] = {}
        self.law = self._make_law()
        self.reset()

    def _make_law(self) -> HWLaw:
        v, sta, red, o = self.vehicle, self.sta, self.observers, self.observer
        return HWLaw(v, v.drag_linear_n_s_m, v.drag_quadratic_n_s2_m2, bool(self._drag),
                     self.loop.p, self.min_tilt_cos, (sta[0].k1, sta[1].k1, sta[2].k1, sta[3].k1),
                     (sta[0].k2, sta[1].k2, sta[2].k2, sta[3].k2),
                     (sta[0].v_max, sta[1].v_max, sta[2].v_max, sta[3].v_max),
                     (red[0].k1, red[1].k1, red[2].k1), (red[0].k2, red[1].k2, red[2].k2),
                     (red[0].periodic, red[1].periodic, red[2].periodic), o.bias_gain,
                     o.dist_max, self.gains.dist_feedforward, *self.thrust_range,
                     self.gains.yaw_reserve_frac, self._rates_less_delta)

    def reset(self) -> None:
        """Forget every filter, integral and observer state; rotors assumed at hover."""
        self.loop.reset()
        for s in self.sta:
            s.reset()
        for o in self.observers:
            o.reset()
        self.observer.reset()
        self._fresh = True
        self._acc: Vec3 = (0.0, 0.0, 0.0)  # known acceleration of the command held
        self._wg = 0.0
        v = self.vehicle
        self._last = Command(clamp(v.mass_kg * v.gravity_m_s2, *self.thrust_range),
                             (0.0, 0.0, 0.0))
        #: channels whose command was limited at the last update (z, phi, theta, psi)
        self.limited: Flags = (False, False, False, False)
        #: (H18) the Euler-rate feed-forward of the attitude output at the last update
        self.euler_rate_ff: Vec3 = (0.0, 0.0, 0.0)

    def follow_rate_loop(self, attitude_gain: Vec3, integrates_rates: bool = False) -> None:
        """(H19) The rate output to an autopilot whose rate loop is tuned to follow an
        attitude P of ``attitude_gain`` (1/s, roll, pitch, yaw; MC_*_P, ATC_ANG_*_P): the
        manifold rates' slope at e = 0 kept within it, ``delta_i >= (c_i / k_i)^2``.
        ``integrates_rates``: the autopilot integrates the rates into its own attitude target
        and closes its angle loop on it (ArduCopter's ``input_rate_bf_roll_pitch_yaw``) and
        the offboard does not cancel it; that loop already answers the kinematic disturbance,
        so H17's delta_hat is left out."""
        self._slope_max = attitude_gain
        self._rates_less_delta = 0.0 if integrates_rates else 1.0
        self.law = self._make_law()
        self._dt = -1.0
        self._tuned.clear()

    def linear_horizon(self, dt: float) -> float:
        """The period h* at which the near-zero linear gains are floored (slope <= 1/h*, H12):
        ``max(dt, (dt/2 + loop_delay) / delay_margin)``."""
        g = self.gains
        return max(dt, (0.5 * dt + g.loop_delay_s) / g.delay_margin)

    def period(self, dt: float) -> HWPeriod:
        """The constants of :func:`hw_step` for a control held over ``dt`` > 0."""
        if dt != self._dt:
            self._retune(dt)
        assert self._period is not None
        return self._period

    def state(self) -> HWState:
        """The state :func:`hw_step` takes, as this law's parts hold it."""
        pf, tf, red = self.loop.phi_filter, self.loop.theta_filter, self.observers
        return HWState(self._fresh, (0.0 if pf._x is None else pf._x, pf._v),
                       (0.0 if tf._x is None else tf._x, tf._v),
                       (self.sta[0].v, self.sta[1].v, self.sta[2].v, self.sta[3].v),
                       (red[0].state(), red[1].state(), red[2].state()), self.observer.state(),
                       self._acc, self._wg, self._last, self.limited, self.euler_rate_ff)

    def set_state(self, st: HWState) -> None:
        """Hand ``st`` (of :func:`hw_step`) back to this law's parts."""
        self._fresh = st.fresh
        if not st.fresh:
            pf, tf = self.loop.phi_filter, self.loop.theta_filter
            (pf._x, pf._v), (tf._x, tf._v) = st.phi, st.theta
        for sta, v in zip(self.sta, st.sta_v, strict=True):
            sta.v = v
        for red, rs in zip(self.observers, st.red, strict=True):
            red.set_state(rs)
        self.observer.set_state(st.obs)
        self._acc, self._wg, self._last = st.acc, st.wg, st.last
        self.limited, self.euler_rate_ff = st.limited, st.euler_rate_ff

    def update(self, t: float, s: VehicleState, r: Reference, dt: float) -> tuple[
            Command, ControlStatus]:
        if not inputs_finite(s, dt):
            return self._hold(r)  # the wrapper should reject these; never let one in
        last = self._last
        cmd, status, st = hw_step(self.law, self.period(dt), self.state(), s, r, dt)
        self.set_state(st)
        if cmd is last:  # held: the torques demanded were not finite
            return self._hold(r)
        return cmd, status

    def _hold(self, r: Reference) -> tuple[Command, ControlStatus]:
        """The last command again (hover before the first): the answer to an input that is
        not finite (:func:`hw_step` gives the same)."""
        return self._last, _hold_status(r)

    def _retune(self, dt: float) -> None:
        """The surfaces, boundary layers and step constants for a new control period (H12,
        H14-H15, H19), kept per exact dt (a dt that changes at every step costs a lookup)."""
        tuned: _Tuned | None = self._tuned.get(dt) if dt != 0.0 else None  # 0.0, -0.0: one key
        if tuned is None:
            h = self.linear_horizon(dt)
            e0, e1, e2, e3 = (sta.layer_for(h) for sta in self.sta)
            active = tuple(surf.for_period(max(h, 1.0 / k)) for surf, k in
                           zip(self.surfaces, (math.inf, *self._slope_max), strict=True))
            a0, a1, a2, a3 = active
            period = HWPeriod((a0.c, a1.c, a2.c, a3.c), (a0.delta, a1.delta, a2.delta, a3.delta),
                              (e0, e1, e2, e3), self.observer._gains(dt),
                              self.loop.phi_filter.step_coefficients(dt))
            tuned = (active, (e0, e1, e2, e3), period)
            if len(self._tuned) >= PER_DT_CACHE:
                self._tuned.clear()
            self._tuned[dt] = tuned
        self._active, self._eps, self._period = tuned
        self._dt = dt


__all__ = ["HWLaw", "HWPeriod", "HWState", "HardwareSOSMC", "hw_step"]
