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

from smc_offboard.control import attitude_solve
from smc_offboard.control.flatmap import PositionLoop
from smc_offboard.control.observers import PER_DT_CACHE, RobustDifferentiator, TranslationObserver
from smc_offboard.control.saturation import clamp, limit_command
from smc_offboard.control.super_twisting import SuperTwisting
from smc_offboard.control.surfaces import SecondOrderSurface
from smc_offboard.core.frames import wrap_pi
from smc_offboard.core.params import PositionLoopParams, SOSMCHWGains, VehicleParams
from smc_offboard.core.types import Command, ControlStatus, Reference, Vec3, VehicleState
from smc_offboard.model import allocation, dynamics

#: the surfaces and boundary layers of one control period (:meth:`HardwareSOSMC._retune`)
_Tuned = tuple[tuple[SecondOrderSurface, ...], tuple[float, float, float, float]]


class HardwareSOSMC:
    """update(t, state, reference, dt) -> (Command, ControlStatus); no I/O inside."""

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
        #: (surfaces, layers) of :meth:`_retune` per dt
        self._tuned: dict[float, _Tuned] = {}
        self.reset()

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
        self.limited: tuple[bool, bool, bool, bool] = (False, False, False, False)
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
        self._dt = -1.0
        self._tuned.clear()

    def linear_horizon(self, dt: float) -> float:
        """The period h* at which the near-zero linear gains are floored (slope <= 1/h*, H12):
        ``max(dt, (dt/2 + loop_delay) / delay_margin)``."""
        g = self.gains
        return max(dt, (0.5 * dt + g.loop_delay_s) / g.delay_margin)

    def _hold(self, r: Reference) -> tuple[Command, ControlStatus]:
        """The last command again (hover before the first), no state touched: the answer to
        an input that is not finite."""
        z4 = (0.0, 0.0, 0.0, 0.0)
        return self._last, ControlStatus(z4, z4, z4, z4, z4, (0.0, 0.0, r.yaw_rad))

    def _drag_acc(self, vel: Vec3, euler: Vec3) -> Vec3:
        """(H13b) The vehicle file's drag as a world acceleration at velocity ``vel``: R D(R^T v)
        / m, D per body axis -(k_lin + k_quad |v_b|) v_b (the plant's eqs 17-19)."""
        v = self.vehicle
        rows = dynamics.rotation(*euler)
        vb = [rows[0][j] * vel[0] + rows[1][j] * vel[1] + rows[2][j] * vel[2] for j in range(3)]
        f = [dynamics.axis_drag(kl, kq, u) / v.mass_kg for kl, kq, u in
             zip(v.drag_linear_n_s_m, v.drag_quadratic_n_s2_m2, vb, strict=True)]
        return (rows[0][0] * f[0] + rows[0][1] * f[1] + rows[0][2] * f[2],
                rows[1][0] * f[0] + rows[1][1] * f[1] + rows[1][2] * f[2],
                rows[2][0] * f[0] + rows[2][1] * f[1] + rows[2][2] * f[2])

    # ------------------------------------------------------------------------------ update
    def update(self, t: float, s: VehicleState, r: Reference, dt: float) -> tuple[
            Command, ControlStatus]:
        v = self.vehicle
        if not (dt > 0.0 and math.isfinite(dt) and all(map(math.isfinite, (
                *s.pos_enu_m, *s.vel_enu_m_s, *s.euler_rad, *s.rates_flu_rad_s)))):
            return self._hold(r)  # the wrapper should reject these; never let one in
        if dt != self._dt:
            self._retune(dt)
        pos, vel, drag, dist, refs = self._translation(s, r, dt)
        (phr, phr_d, phr_dd), (thr, thr_d, thr_dd) = refs
        phi, th, psi = s.euler_rad
        trig, tt, euler_d = self._euler_rates(s, dt)
        phi_d, th_d, psi_d = euler_d
        e = (pos[2] - r.pos_enu_m[2], phi - phr, th - thr, wrap_pi(psi - r.yaw_rad))
        ed = (vel[2] - r.vel_enu_m_s[2], phi_d - phr_d, th_d - thr_d,
              psi_d - r.yaw_rate_rad_s)
        sigma = [0.0] * 4
        ueq = [0.0] * 4
        usw = [0.0] * 4
        for i in range(4):
            sigma[i], ueq[i] = self._active[i].evaluate(e[i], ed[i])  # (H1)-(H2)
            usw[i] = self.sta[i].control(sigma[i], self._eps[i])  # (H4)

        # altitude (H3): T = m (g + z''_ref + u_eq + u_sta) / (c_phi c_theta), in its range
        cc = max(trig[1] * trig[3], self.min_tilt_cos)
        acc_z = r.acc_enu_m_s2[2] - dist[2] + ueq[0] + usw[0]
        t_lo, t_hi = self.thrust_range
        thrust_des = v.mass_kg * (v.gravity_m_s2 + acc_z) / cc
        thrust = clamp(thrust_des, t_lo, t_hi)

        # attitude (H3): desired Euler accelerations -> omega' -> tau (errata: joint solve)
        demand = (phr_dd + ueq[1] + usw[1], thr_dd + ueq[2] + usw[2],
                  r.yaw_acc_rad_s2 + ueq[3] + usw[3])
        limited = self._torque_command(thrust, trig, s.rates_flu_rad_s, euler_d, demand)
        if limited is None:
            return self._hold(r)
        cmd, tau_dem = limited
        self._anti_windup(thrust_des, cmd, tau_dem, trig, tt, demand, sigma, dt)
        rates_des = self._rate_output(trig, e, phr_d, thr_d, r)
        self._acc = self._acceleration(cmd, trig, psi, drag)
        self._wg = allocation.rotor_speed_sum(allocation.inverse(
            (cmd.thrust_n, *cmd.torque_flu_nm), v))
        status = ControlStatus(tuple(sigma), e, ed, tuple(ueq), tuple(usw),  # type: ignore[arg-type]
                               (phr, thr, r.yaw_rad), rates_des)
        self._last = cmd
        return cmd, status

    def _retune(self, dt: float) -> None:
        """The surfaces and boundary layers for a new control period (H12, H19), kept per
        exact dt (a dt that changes at every step costs a lookup)."""
        tuned: _Tuned | None = self._tuned.get(dt) if dt != 0.0 else None  # 0.0, -0.0: one key
        if tuned is None:
            h = self.linear_horizon(dt)
            e0, e1, e2, e3 = (sta.layer_for(h) for sta in self.sta)
            tuned = (tuple(surf.for_period(max(h, 1.0 / k)) for surf, k in
                           zip(self.surfaces, (math.inf, *self._slope_max), strict=True)),
                     (e0, e1, e2, e3))
            if len(self._tuned) >= PER_DT_CACHE:
                self._tuned.clear()
            self._tuned[dt] = tuned
        self._active, self._eps = tuned
        self._dt = dt

    def _translation(self, s: VehicleState, r: Reference, dt: float) -> tuple[
            Vec3, Vec3, Vec3, Vec3, tuple[Vec3, Vec3]]:
        """(H13-H16) Observed position and velocity, the drag, the disturbance fed forward
        and the attitude references (phi, theta: value, rate, acceleration) of the x-y loop."""
        pos, vel = self.observer.update(s.pos_enu_m, s.vel_enu_m_s, self._acc, dt)
        phi, th, _ = s.euler_rad
        drag = self._drag_acc(vel, s.euler_rad) if self._drag else (0.0, 0.0, 0.0)
        ff = self.gains.dist_feedforward
        d_obs = self.observer.d
        dist = (ff[0] * d_obs[0] + drag[0], ff[1] * d_obs[1] + drag[1],
                ff[2] * d_obs[2] + drag[2])
        acc_ref = r.acc_enu_m_s2
        r_xy = Reference(r.pos_enu_m, r.vel_enu_m_s, (acc_ref[0] - dist[0], acc_ref[1] - dist[1],
                                                     acc_ref[2]), *r[3:])
        if self._fresh:  # bumpless start: the attitude references leave from the attitude
            self.loop.phi_filter.reset(phi)
            self.loop.theta_filter.reset(th)
            self._fresh = False
        refs = self.loop.update(VehicleState(s.t_s, pos, vel, *s[3:]), r_xy, dt)
        return pos, vel, drag, dist, refs

    def _euler_rates(self, s: VehicleState, dt: float) -> tuple[
            tuple[float, float, float, float], float, Vec3]:
        """(H9-H11) (sin phi, cos phi, sin theta, cos theta), tan theta and the Euler rates:
        W omega from the gyro plus the observed kinematic disturbance."""
        phi, th, _ = s.euler_rad
        P, Q, R = s.rates_flu_rad_s
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(th), math.cos(th)
        ct = math.copysign(max(abs(ct), 1e-6), ct)
        tt = st / ct
        qs_rc = Q * sf + R * cf
        qc_rs = Q * cf - R * sf
        w_omega = (P + qs_rc * tt, qc_rs, qs_rc / ct)
        obs = self.observers
        return (sf, cf, st, ct), tt, (obs[0].update(phi, w_omega[0], dt),
                                      obs[1].update(th, w_omega[1], dt),
                                      obs[2].update(s.euler_rad[2], w_omega[2], dt))

    def _torque_command(self, thrust: float, trig: tuple[float, float, float, float],
                        rates: Vec3, euler_d: Vec3, demand: Vec3) -> tuple[Command, Vec3] | None:
        """(H3, H7-H8) The command inside the motor envelope for the demanded Euler
        accelerations, and the torques demanded; None when they are not finite."""
        v = self.vehicle
        sf, cf, _, ct = trig
        (b0, b1, _), omega_dot = attitude_solve.body_acceleration(trig, rates, euler_d, demand)
        ixx, iyy, izz = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2
        gyro = attitude_solve.gyroscopic(v, rates, self._wg)
        tau_des = attitude_solve.torques(v, rates, omega_dot, self._wg)
        if not all(map(math.isfinite, (thrust, *tau_des))):
            return None
        tau_dem = tau_des
        cmd = limit_command(thrust, tau_des, v, self.gains.yaw_reserve_frac)
        tz = cmd.torque_flu_nm[2]
        if tz != tau_des[2] and abs(cf * ct) > 1e-3:
            # yaw limited (H8): keep omega'_z at its limit and solve phi'', theta'' for
            # omega'_x, omega'_y, so that the yaw shortfall stays in the psi channel
            dR = (tz - gyro[2]) / izz
            b2 = (dR + sf * b1) / (cf * ct)
            dP, dQ, _ = attitude_solve.body_rates(trig, (b0, b1, b2))
            tau_des = (ixx * dP + gyro[0], iyy * dQ + gyro[1], tau_des[2])
            cmd = limit_command(thrust, tau_des, v, self.gains.yaw_reserve_frac)
        return cmd, tau_dem

    def _anti_windup(self, thrust_des: float, cmd: Command, tau_dem: Vec3,
                     trig: tuple[float, float, float, float], tt: float, demand: Vec3,
                     sigma: list[float], dt: float) -> None:
        """(H6) Integrate each super-twisting channel unless its limit holds it that way."""
        v = self.vehicle
        sf, cf, _, ct = trig
        t_lo, t_hi = self.thrust_range
        blocked = [0.0] * 4
        if thrust_des > t_hi:
            blocked[0] = 1.0
        elif thrust_des < t_lo:
            blocked[0] = -1.0
        # Euler-acceleration shortfall W J^-1 (tau - tau_demanded) of the limited torques
        dx = (cmd.torque_flu_nm[0] - tau_dem[0]) / v.ixx_kg_m2
        dy = (cmd.torque_flu_nm[1] - tau_dem[1]) / v.iyy_kg_m2
        dz = (cmd.torque_flu_nm[2] - tau_dem[2]) / v.izz_kg_m2
        short = (dx + sf * tt * dy + cf * tt * dz, cf * dy - sf * dz, (sf * dy + cf * dz) / ct)
        for i in range(3):  # a channel is held when it lost a share of its own demand
            tol = 1e-3 * abs(demand[i]) + 1e-9
            if short[i] < -tol:
                blocked[i + 1] = 1.0
            elif short[i] > tol:
                blocked[i + 1] = -1.0
        for i in range(4):
            self.sta[i].integrate(sigma[i], self._eps[i], dt, blocked[i])
        self.limited = (blocked[0] != 0.0, blocked[1] != 0.0, blocked[2] != 0.0,
                        blocked[3] != 0.0)

    def _rate_output(self, trig: tuple[float, float, float, float],
                     e: tuple[float, float, float, float], phr_d: float, thr_d: float,
                     r: Reference) -> Vec3:
        """(H17) The manifold rates less the observed kinematic disturbance, as body rates;
        (H18) the attitude output's Euler-rate feed-forward."""
        obs, kd = self.observers, self._rates_less_delta
        rp = phr_d + self._active[1].manifold_rate(e[1]) - kd * obs[0].z
        rt = thr_d + self._active[2].manifold_rate(e[2]) - kd * obs[1].z
        ry = r.yaw_rate_rad_s + self._active[3].manifold_rate(e[3]) - kd * obs[2].z
        self.euler_rate_ff = (phr_d - obs[0].z, thr_d - obs[1].z, r.yaw_rate_rad_s - obs[2].z)
        return attitude_solve.body_rates(trig, (rp, rt, ry))

    def _acceleration(self, cmd: Command, trig: tuple[float, float, float, float], psi: float,
                      drag: Vec3) -> Vec3:
        """The acceleration ``cmd`` gives at this attitude, for the next observer step."""
        v = self.vehicle
        sf, cf, st, ct = trig
        sp, cp = math.sin(psi), math.cos(psi)
        f = cmd.thrust_n / v.mass_kg
        return (f * (cf * st * cp + sf * sp) + drag[0], f * (cf * st * sp - sf * cp)
                + drag[1], f * cf * ct - v.gravity_m_s2 + drag[2])


__all__ = ["HardwareSOSMC"]
