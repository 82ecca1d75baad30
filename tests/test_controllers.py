"""The controllers: the paper's three sliding-mode laws (eqs 26-46), their surfaces and filters,
and the contract every controller (``sosmc_hw`` and ``px4_cascade`` included) keeps.

Contract tests run over every controller; equivalence tests pin the joint torque solve and the
exact altitude law against the literal (37), (44), (45) and the tau_z law with the errata fixes.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from smc_offboard.control import CONTROLLERS as ALL_CONTROLLERS
from smc_offboard.control import PAPER_CONTROLLERS as CONTROLLERS
from smc_offboard.control import make_controller
from smc_offboard.control.filters import CommandFilter, LowPass
from smc_offboard.control.flatmap import flat_attitude
from smc_offboard.control.surfaces import (
    LinearSurface,
    SecondOrderSurface,
    sig_half,
    sig_half_slope,
)
from smc_offboard.core.types import Reference, VehicleState
from smc_offboard.model import allocation
from smc_offboard.model.dynamics import (
    PlantConstants,
    PlantInput,
    derivatives,
    from_vehicle_state,
    rotation,
)

TS = 1e-3


def ctrl(name, gains, vehicle, position_loop):
    return make_controller(name, gains[name], vehicle, position_loop)


def hover_ref(pos=(1.0, -2.0, 3.0), yaw=0.4, yaw_rate=0.0, yaw_acc=0.0) -> Reference:
    return Reference(pos, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), yaw, yaw_rate, yaw_acc)


def state(pos=(1.0, -2.0, 3.0), vel=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.4),
          rates=(0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(0.0, pos, vel, euler, rates)


def finite(cmd) -> bool:
    return all(math.isfinite(v) for v in (cmd.thrust_n, *cmd.torque_flu_nm))


def sgn(x: float) -> float:
    return float(np.sign(x))


# ---------------------------------------------------------------------------------------------
# Contract tests (over every controller where marked ALL_CONTROLLERS)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ALL_CONTROLLERS)
def test_at_reference_hover_command_is_finite_hover_thrust_and_zero_torque(
        name, gains, vehicle, position_loop):
    """GIVEN the vehicle exactly on a hover reference (e = 0, e' = 0 on every channel, where
    |e|^-1/2 and sgn(sigma) are singular) WHEN updated, repeatedly THEN the command is finite,
    T = m g and tau = 0."""
    c = ctrl(name, gains, vehicle, position_loop)
    for k in range(5):
        cmd, status = c.update(k * TS, state(), hover_ref(), TS)
        assert finite(cmd)
        assert cmd.thrust_n == pytest.approx(vehicle.mass_kg * vehicle.gravity_m_s2, rel=1e-12)
        assert_allclose(cmd.torque_flu_nm, (0.0, 0.0, 0.0), atol=1e-12)
        assert_allclose(status.sigma, (0, 0, 0, 0), atol=1e-12)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_at_reference_on_a_tilted_flat_attitude_thrust_is_mg_over_cphi_ctheta(
        name, gains, vehicle, position_loop):
    """GIVEN a reference accelerating sideways (a = (2, -1, 0.5) m/s^2) and the vehicle at its
    position, velocity and flat attitude, not rotating, on a fresh controller (its command
    filter starts at rest on its input) THEN e = e' = 0, T = m (g + z''_ref) / (c_phi c_theta)
    and tau = 0."""
    acc = (2.0, -1.0, 0.5)
    ref = Reference((0.0, 0.0, 2.0), (0.3, 0.2, 0.1), acc, 0.3)
    phi, th = flat_attitude(*acc, 0.3, vehicle.gravity_m_s2)
    c = ctrl(name, gains, vehicle, position_loop)
    cmd, status = c.update(0.0, state((0.0, 0.0, 2.0), (0.3, 0.2, 0.1), (phi, th, 0.3)), ref, TS)
    assert finite(cmd)
    assert_allclose(status.error, (0, 0, 0, 0), atol=1e-12)
    expected = vehicle.mass_kg * (vehicle.gravity_m_s2 + acc[2]) / (math.cos(phi) * math.cos(th))
    assert cmd.thrust_n == pytest.approx(expected, rel=1e-12)
    assert_allclose(cmd.torque_flu_nm, (0.0, 0.0, 0.0), atol=1e-12)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_at_zero_error_with_nonzero_error_rate_command_is_finite(
        name, gains, vehicle, position_loop):
    """GIVEN e = 0 and e' != 0 on every channel (z' = 0.3 m/s, P, Q, R != 0 with the attitude on
    its reference) THEN the command is finite and, for the second-order surfaces, the
    equivalent term is the regularised -c e' / sqrt(delta) (slope of sig at 0 is delta^-1/2)."""
    c = ctrl(name, gains, vehicle, position_loop)
    s = state(vel=(0.0, 0.0, 0.3), rates=(0.4, -0.5, 0.6))
    cmd, status = c.update(0.0, s, hover_ref(), TS)
    assert finite(cmd)
    assert_allclose(status.error, (0, 0, 0, 0), atol=1e-15)
    assert all(abs(v) > 0.1 for v in status.error_rate)
    g = gains[name]
    if name == "fosmc":
        expected = [-lam * ed for lam, ed in zip(g.lam.as_tuple(), status.error_rate)]
    else:
        deltas = (g.reg_length_m, g.reg_angle_rad, g.reg_angle_rad, g.reg_angle_rad)
        expected = [-cc * ed / math.sqrt(dl)
                    for cc, ed, dl in zip(g.c.as_tuple(), status.error_rate, deltas)]
    assert_allclose(status.u_eq, expected, rtol=1e-12)


@pytest.mark.parametrize("name", ALL_CONTROLLERS)
@pytest.mark.parametrize("dz", [-0.5, -0.01])
def test_sign_vehicle_below_reference_gives_more_than_hover_thrust(
        name, gains, vehicle, position_loop, dz):
    """GIVEN the vehicle below a hover reference, at rest, level THEN T > m g."""
    c = ctrl(name, gains, vehicle, position_loop)
    cmd, _ = c.update(0.0, state(pos=(1.0, -2.0, 3.0 + dz)), hover_ref(), TS)
    assert cmd.thrust_n > vehicle.mass_kg * vehicle.gravity_m_s2
    c.reset()
    cmd, _ = c.update(0.0, state(pos=(1.0, -2.0, 3.0 - dz)), hover_ref(), TS)
    assert cmd.thrust_n < vehicle.mass_kg * vehicle.gravity_m_s2


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("axis", [0, 1, 2], ids=["roll", "pitch", "yaw"])
@pytest.mark.parametrize("err", [0.1, -0.1])
def test_sign_attitude_error_gives_opposing_torque(name, gains, vehicle, position_loop, axis,
                                                   err):
    """GIVEN hover, at rest, with one Euler angle off its reference by err (the x-y loop asks
    for phi_ref = theta_ref = 0) THEN that axis' torque has the sign of -err and is the
    largest."""
    euler = [0.0, 0.0, 0.4]
    euler[axis] += err
    c = ctrl(name, gains, vehicle, position_loop)
    cmd, status = c.update(0.0, state(euler=tuple(euler)), hover_ref(), TS)
    assert status.attitude_ref_rad == (0.0, 0.0, 0.4)
    tau = cmd.torque_flu_nm
    assert np.sign(tau[axis]) == -np.sign(err)
    assert abs(tau[axis]) == max(abs(v) for v in tau)


# ---------------------------------------------------------------------------------------------
# Equivalence: joint solve == literal (37), (44), (45) and the tau_z law
# ---------------------------------------------------------------------------------------------
def _asymmetric(v):
    return dataclasses.replace(v, ixx_kg_m2=0.011, iyy_kg_m2=0.017, izz_kg_m2=0.029,
                               rotor_inertia_kg_m2=4.0e-4)


def _desired_second_derivative(surface, beta, e, ed, acc_ref):
    """e''_des = ref'' + (equivalent) - beta sgn(sigma), written out from the paper."""
    if isinstance(surface, SecondOrderSurface):
        dl = surface.delta
        sigma = ed + surface.c * e * (e * e + dl * dl) ** -0.25
        slope = (0.5 * e * e + dl * dl) * (e * e + dl * dl) ** -1.25  # -> 1/(2|e|^1/2)
        eq = -surface.c * slope * ed
    else:
        sigma = ed + surface.lam * e
        eq = -surface.lam * ed
    return acc_ref + eq - beta * sgn(sigma)


def _literal_laws(v, s, ref, att_ref, c, wg):
    """T of (37), tau_x of (44), tau_y of (45), tau_z law, with errata 3-7, using the plant's
    Q', R' under the controller's own torques (the algebraic loop closed at the solution)."""
    phi, th, psi = s.euler_rad
    P, Q, R = s.rates_flu_rad_s
    sf, cf, s_t, c_t, t_t = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th), math.tan(th)
    phid = P + Q * sf * t_t + R * cf * t_t  # (23)
    thd = Q * cf - R * sf  # (24)
    psid = Q * sf / c_t + R * cf / c_t  # (25)
    phr, thr = att_ref
    zdd = _desired_second_derivative(c.surfaces[0], c.beta[0], s.pos_enu_m[2] - ref.pos_enu_m[2],
                                     s.vel_enu_m_s[2] - ref.vel_enu_m_s[2], ref.acc_enu_m_s2[2])
    phdd = _desired_second_derivative(c.surfaces[1], c.beta[1], phi - phr, phid, 0.0)
    thdd = _desired_second_derivative(c.surfaces[2], c.beta[2], th - thr, thd, 0.0)
    e_psi = math.atan2(math.sin(psi - ref.yaw_rad), math.cos(psi - ref.yaw_rad))
    psdd = _desired_second_derivative(c.surfaces[3], c.beta[3], e_psi, psid - ref.yaw_rate_rad_s,
                                      ref.yaw_acc_rad_s2)
    x = from_vehicle_state(s)
    uu, vv, ww = x[3:6]
    g, m = v.gravity_m_s2, v.mass_kg
    A1, A2 = c_t * sf, c_t * cf
    A1d = -s_t * thd * sf + c_t * cf * phid
    A2d = -s_t * thd * cf - c_t * sf * phid
    ud = R * vv - Q * ww + g * s_t  # (17)
    vd = P * ww - R * uu - g * sf * c_t  # (18)
    # (37): T = m/A2 [z''_des + c_t th' u + s_t u' - A1' v - A1 v' - A2' w - A2 Q u + A2 P v
    #                 + A2^2 g]
    T = m / A2 * (zdd + c_t * thd * uu + s_t * ud - A1d * vv - A1 * vd - A2d * ww
                  - A2 * Q * uu + A2 * P * vv + A2 * A2 * g)

    ixx, iyy, izz, izzm = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.rotor_inertia_kg_m2
    a1, a2 = (iyy - izz) / ixx, izzm / ixx
    b1, b2 = (izz - ixx) / iyy, izzm / iyy
    d1 = (ixx - iyy) / izz
    A3, A4 = sf * t_t, cf * t_t
    A3d = cf * phid * t_t + sf * thd / c_t**2
    A4d = -sf * phid * t_t + cf * thd / c_t**2
    A5, A6 = sf / c_t, cf / c_t
    A5d = cf * phid / c_t + sf * s_t * thd / c_t**2
    A6d = -sf * phid / c_t + cf * s_t * thd / c_t**2

    def laws(Qd, Rd):
        tx = ixx * (-a1 * Q * R + a2 * wg * Q - Qd * A3 - Q * A3d - Rd * A4 - R * A4d + phdd)
        ty = iyy / cf * (thdd - b1 * P * R * cf - b2 * P * wg * cf + Q * sf * phid + Rd * sf
                         + R * cf * phid)
        tz = izz / A6 * (psdd - Q * A5d - Qd * A5 - R * A6d - d1 * P * Q * A6)
        return T, tx, ty, tz
    return laws


angles = st.floats(-0.6, 0.6)
rates = st.floats(-2.0, 2.0)
vels = st.floats(-2.0, 2.0)


def _check_equivalence(name, gains, vehicle, position_loop, s, ref, guard=None) -> list[float]:
    v = _asymmetric(vehicle)
    c = make_controller(name, gains[name], v, position_loop)
    consts = PlantConstants.of(v)
    wg, used = 0.0, []
    for _ in range(2):
        cmd, status = c.update(0.0, s, ref, TS)
        if guard is not None:  # sgn is discontinuous at 0: compare away from it
            guard(min(abs(x) for x in status.sigma) > 1e-9)
        u = PlantInput(cmd.thrust_n, *cmd.torque_flu_nm, wg)
        xdot = derivatives(from_vehicle_state(s), u, consts)
        laws = _literal_laws(v, s, ref, status.attitude_ref_rad[:2], c, wg)
        assert_allclose((cmd.thrust_n, *cmd.torque_flu_nm), laws(xdot[7], xdot[8]),
                        rtol=1e-9, atol=1e-9)
        used.append(wg)
        wg = allocation.rotor_speed_sum(allocation.inverse((cmd.thrust_n, *cmd.torque_flu_nm), v))
    return used


@pytest.mark.parametrize("name", ["sosmc", "fosmc"])
@given(euler=st.tuples(angles, angles, st.floats(-3.0, 3.0)), pqr=st.tuples(rates, rates, rates),
       vel=st.tuples(vels, vels, vels), dz=st.floats(-1.0, 1.0),
       yaw=st.tuples(st.floats(-3.0, 3.0), st.floats(-1, 1), st.floats(-2, 2)))
@settings(max_examples=60, deadline=None)
def test_joint_torque_solve_equals_literal_per_axis_laws(name, gains, vehicle, position_loop,
                                                         euler, pqr, vel, dz, yaw):
    """GIVEN a random state (Ixx != Iyy != Izz, a large rotor inertia) WHEN the controller
    computes (T, tau) and the plant gives Q', R' under those torques THEN (T, tau) equals the
    literal (37), (44), (45) and tau_z law evaluated with that Q', R' -- with W_G = 0 on the
    first call and W_G of the first command on the second."""
    s = VehicleState(0.0, (0.5, -0.5, 2.0 + dz), vel, euler, pqr)
    ref = Reference((0.3, -0.2, 2.0), (0.1, 0.2, 0.05), (0.0, 0.0, 0.3), *yaw)
    _check_equivalence(name, gains, vehicle, position_loop, s, ref, assume)


@pytest.mark.parametrize("name", ["sosmc", "fosmc"])
def test_joint_torque_solve_equals_literal_laws_with_gyroscopic_terms_active(
        name, gains, vehicle, position_loop):
    """GIVEN a rotating, tilted vehicle below its reference (so T > 0 and the rotors of the first
    command give W_G != 0) THEN the equivalence holds on the second call, where the a2, b2
    terms of (44)-(45) carry W_G."""
    s = VehicleState(0.0, (0.5, -0.5, 1.7), (0.5, -0.3, 0.2), (0.3, -0.2, 1.0), (1.0, -1.5, 0.7))
    ref = Reference((0.3, -0.2, 2.0), (0.1, 0.2, 0.05), (0.0, 0.0, 0.3), 0.5, 0.2, 0.1)
    used = _check_equivalence(name, gains, vehicle, position_loop, s, ref)
    assert abs(used[1]) > 50.0  # rad/s: the gyroscopic terms are exercised


# ---------------------------------------------------------------------------------------------
# Surfaces
# ---------------------------------------------------------------------------------------------
@given(e=st.floats(0.1, 100.0) | st.floats(-100.0, -0.1), delta=st.floats(1e-4, 0.01))
def test_sig_half_tends_to_sqrt_abs_e_sgn_e_for_e_much_larger_than_delta(e, delta):
    """GIVEN |e| >= 10 delta THEN e (e^2 + delta^2)^-1/4 = |e|^1/2 sgn(e) (1 + delta^2/e^2)^-1/4,
    within delta^2 / (4 e^2) of the unregularised value, and exact for delta = 0."""
    exact = math.sqrt(abs(e)) * math.copysign(1.0, e)
    assert abs(sig_half(e, delta) / exact - 1.0) <= delta**2 / (4 * e * e) + 1e-14
    assert sig_half(e, 0.0) == pytest.approx(exact, rel=1e-14)
    # slope ratio (1 + 2x)(1 + x)^-5/4 = 1 + 3x/4 + O(x^2), x = delta^2 / e^2
    ratio = sig_half_slope(e, delta) * 2.0 * math.sqrt(abs(e))
    assert 0.0 <= ratio - 1.0 <= delta**2 / (e * e)


@given(e=st.floats(-0.2, 0.2), delta=st.floats(1e-3, 0.05))
def test_sig_half_slope_is_its_derivative_and_finite_at_zero(e, delta):
    """GIVEN any e, delta > 0 THEN sig_half_slope = d sig_half / de (central differences) and
    at e = 0 it is delta^-1/2 (finite)."""
    h = 1e-6 * delta
    fd = (sig_half(e + h, delta) - sig_half(e - h, delta)) / (2 * h)
    assert sig_half_slope(e, delta) == pytest.approx(fd, rel=1e-5)
    assert sig_half_slope(0.0, delta) == pytest.approx(delta**-0.5, rel=1e-12)
    assert sig_half(0.0, delta) == 0.0


@given(e=st.floats(-1, 1), ed=st.floats(-5, 5))
def test_surfaces_sigma_and_equivalent_term(e, ed):
    """sigma = e' + c sig(e) (27), equivalent e'' = -c sig'(e) e' (34); linear: e' + lam e."""
    s = SecondOrderSurface(17.0, 0.01)
    sigma, eq = s.evaluate(e, ed)
    assert sigma == pytest.approx(ed + 17.0 * e * (e * e + 1e-4) ** -0.25)
    # sigma' = e'' + c sig'(e) e' = 0 on e'' = equivalent
    h = 1e-7
    sig_dot = (s.evaluate(e + h * ed, ed + h * eq)[0]
               - s.evaluate(e - h * ed, ed - h * eq)[0]) / (2 * h)
    assert sig_dot == pytest.approx(0.0, abs=1e-4 * (1 + abs(ed)) * 17 * 10)
    assert LinearSurface(3.0).evaluate(e, ed) == pytest.approx((ed + 3.0 * e, -3.0 * ed))


# ---------------------------------------------------------------------------------------------
# SOSMC-HGA (eq 46)
# ---------------------------------------------------------------------------------------------
def test_hga_equals_sosmc_while_every_sigma_is_outside_the_band(gains, vehicle, position_loop):
    """GIVEN the same sequence of 200 states (large errors: |sigma| > sigma_d on every channel)
    fed to a fresh SOSMC and a fresh SOSMC-HGA THEN the commands are equal at every step."""
    rng = np.random.default_rng(7)
    a = ctrl("sosmc", gains, vehicle, position_loop)
    b = ctrl("sosmc_hga", gains, vehicle, position_loop)
    sigma_d = gains["sosmc_hga"].hga.sigma_d
    ref = Reference((0.0, 0.0, 2.0), (0.2, 0.0, 0.1), (0.0, 0.1, 0.0), 0.2, 0.1, 0.0)
    for k in range(200):
        signs = rng.choice([-1.0, 1.0], size=4)
        mags = rng.uniform(0.2, 0.5, size=4)
        s = VehicleState(k * TS, (0.1, -0.1, 2.0 + signs[0] * mags[0]),
                         tuple(rng.uniform(-0.05, 0.05, size=3)),
                         (signs[1] * mags[1], signs[2] * mags[2], 0.2 + signs[3] * mags[3]),
                         tuple(rng.uniform(-0.05, 0.05, size=3)))
        ca, sa = a.update(k * TS, s, ref, TS)
        cb, sb = b.update(k * TS, s, ref, TS)
        assert min(abs(x) for x in sa.sigma) > sigma_d  # precondition of the claim
        assert_allclose((cb.thrust_n, *cb.torque_flu_nm), (ca.thrust_n, *ca.torque_flu_nm),
                        rtol=1e-12, atol=1e-15)
        assert sb.u_sw == sa.u_sw


def test_hga_switching_term_inside_band_is_the_low_pass_output(gains, vehicle, position_loop):
    """GIVEN a fresh SOSMC-HGA, 30 steps with large positive errors (|sigma| > sigma_d) then
    80 steps with tiny positive errors (|sigma| <= sigma_d) THEN out of the band u_sw =
    -beta sgn(sigma), and inside it u_sw = the low-pass K/(Ts+1) of -beta sgn(sigma), which for
    this constant input is y_n = -K beta (1 - exp(-n Ts / T)) with n counting every step."""
    g = gains["sosmc_hga"]
    c = ctrl("sosmc_hga", gains, vehicle, position_loop)
    ref = hover_ref()
    K, T = g.hga.gain.as_tuple(), g.hga.time_constant_s.as_tuple()
    beta = g.beta.as_tuple()
    for n in range(1, 111):
        err = 0.3 if n <= 30 else 1e-5
        s = state(pos=(1.0, -2.0, 3.0 + err), euler=(err, err, 0.4 + err))
        _, status = c.update(n * TS, s, ref, TS)
        assert status.attitude_ref_rad[:2] == (0.0, 0.0)
        for i in range(4):
            if n <= 30:
                assert abs(status.sigma[i]) > g.hga.sigma_d
                assert status.u_sw[i] == -beta[i]
            else:
                assert 0.0 < status.sigma[i] <= g.hga.sigma_d
                expected = -K[i] * beta[i] * (1.0 - math.exp(-n * TS / T[i]))
                assert status.u_sw[i] == pytest.approx(expected, rel=1e-9, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# Filters
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("K", "T"), [(0.088, 0.00007), (0.01, 0.0004), (0.2, 0.04)],
                         ids=["psi", "phi", "z"])
def test_low_pass_is_exact_and_stable_even_below_half_the_step(K, T):
    """GIVEN K/(T s + 1) at Ts = 1 ms (the paper's T_psi = 0.07 ms < Ts/2, where forward Euler's
    factor 1 - Ts/T has modulus > 1) WHEN fed a unit step THEN y(k Ts) = K (1 - e^(-k Ts / T))
    at every sample, never beyond K, for 5000 steps."""
    f = LowPass(K, T)
    if T < TS / 2:
        assert abs(1.0 - TS / T) > 1.0  # forward Euler would diverge here
    for k in range(1, 5001):
        y = f.update(1.0, TS)
        assert y == pytest.approx(K * (1.0 - math.exp(-k * TS / T)), rel=1e-9, abs=1e-15)
        assert 0.0 < y <= K
    f.reset()
    assert f.update(-1.0, TS) == pytest.approx(-K * (1.0 - math.exp(-TS / T)))


def test_command_filter_step_response_is_the_critically_damped_closed_form():
    """GIVEN w = 40 rad/s, zeta = 1, at rest on 0 WHEN a unit step is held THEN at t = k Ts
    x = 1 - (1 + w t) e^-wt, x' = w^2 t e^-wt, x'' = w^2 (1 - w t) e^-wt, and x -> 1."""
    w = 40.0
    f = CommandFilter(w, 1.0)
    f.reset(0.0)
    for k in range(1, 1001):
        x, xd, xdd = f.update(1.0, TS)
        t = k * TS
        assert x == pytest.approx(1 - (1 + w * t) * math.exp(-w * t), abs=1e-10)
        assert xd == pytest.approx(w * w * t * math.exp(-w * t), abs=1e-8)
        assert xdd == pytest.approx(w * w * (1 - w * t) * math.exp(-w * t), abs=1e-6)
    assert x == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("zeta", [0.5, 1.0, 2.0])
def test_command_filter_derivatives_match_finite_differences_of_its_output(zeta):
    """GIVEN a smooth input sin(3t) + a step at 0.2 s WHEN filtered at 0.1 ms THEN x' and x''
    match central differences of x and x' (away from the step, where x'' jumps)."""
    h = 1e-4
    f = CommandFilter(40.0, zeta)
    f.reset(0.0)
    out = np.array([f.update(math.sin(3 * k * h) + (0.5 if k * h >= 0.2 else 0.0), h)
                    for k in range(1, 8001)])
    x, xd, xdd = out.T
    fd1 = (x[2:] - x[:-2]) / (2 * h)
    fd2 = (xd[2:] - xd[:-2]) / (2 * h)
    keep = np.abs(np.arange(1, len(x) - 1) * h - 0.2) > 5 * h
    assert_allclose(xd[1:-1][keep], fd1[keep], atol=1e-4 * np.max(np.abs(xd)))
    assert_allclose(xdd[1:-1][keep], fd2[keep], atol=1e-3 * np.max(np.abs(xdd)))


def test_command_filter_first_update_starts_at_rest_on_its_input():
    f = CommandFilter(40.0, 1.0)
    assert f.update(0.3, TS) == (0.3, 0.0, 0.0)
    x, xd, xdd = f.update(0.3, TS)
    assert x == pytest.approx(0.3, abs=1e-15) and abs(xd) < 1e-12 and abs(xdd) < 1e-9


# ---------------------------------------------------------------------------------------------
# Flat mapping and the x-y loop
# ---------------------------------------------------------------------------------------------
@given(a=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
       psi=st.floats(-math.pi, math.pi))
def test_flat_attitude_points_body_z_along_a_plus_g(a, psi):
    """GIVEN a desired acceleration a and yaw psi THEN R(phi_ref, theta_ref, psi) e_z is the unit
    vector of a + g e_z (errata: flat mapping)."""
    g = 9.81
    phi, th = flat_attitude(*a, psi, g)
    ez = np.array(rotation(phi, th, psi))[:, 2]
    f = np.array([a[0], a[1], a[2] + g])
    assert_allclose(ez, f / np.linalg.norm(f), atol=1e-12)


@pytest.mark.parametrize(("offset", "axis", "sign"), [
    ((0.2, 0.0), 1, -1),  # east of the reference: pitch down (theta < 0) to accelerate west
    ((-0.2, 0.0), 1, +1),
    ((0.0, 0.2), 0, +1),  # north of it: roll right (phi > 0) to accelerate south
    ((0.0, -0.2), 0, -1),
])
def test_position_loop_tilts_toward_the_reference(gains, vehicle, position_loop, offset, axis,
                                                  sign):
    """GIVEN the vehicle off a hover reference in x or y, yaw 0, at rest THEN the attitude
    reference tilts body z back toward the reference."""
    c = ctrl("sosmc", gains, vehicle, position_loop)
    ref = hover_ref(yaw=0.0)
    s = state(pos=(1.0 + offset[0], -2.0 + offset[1], 3.0), euler=(0.0, 0.0, 0.0))
    _, status = c.update(0.0, s, ref, TS)
    assert np.sign(status.attitude_ref_rad[axis]) == sign
    assert status.attitude_ref_rad[1 - axis] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_yaw_error_is_taken_the_short_way_across_pi(name, gains, vehicle, position_loop):
    """GIVEN psi = pi - 0.05 and psi_ref = -pi + 0.05 (0.1 rad apart across the cut) THEN
    e_psi = -0.1 rad and tau_z > 0 (turn through pi, not the long way)."""
    c = ctrl(name, gains, vehicle, position_loop)
    _, status = c.update(0.0, state(euler=(0.0, 0.0, math.pi - 0.05)),
                         hover_ref(yaw=-math.pi + 0.05), TS)
    assert status.error[3] == pytest.approx(-0.1, abs=1e-12)
    c.reset()
    cmd, _ = c.update(0.0, state(euler=(0.0, 0.0, math.pi - 0.05)),
                      hover_ref(yaw=-math.pi + 0.05), TS)
    assert cmd.torque_flu_nm[2] > 0.0


@given(e=st.floats(-10.0, 10.0), ed=st.floats(-10.0, 10.0), delta=st.floats(1e-4, 0.5))
def test_surface_evaluate_is_the_sliding_variable_and_its_equivalent_control(e, ed, delta):
    """Equivalence: SecondOrderSurface.evaluate = (e' + c sig(e), -c sig'(e) e') of eqs (27),
    (34) with the regularised sig; LinearSurface.evaluate = (e' + lambda e, -lambda e')."""
    sigma, eq = SecondOrderSurface(17.0, delta).evaluate(e, ed)
    assert sigma == pytest.approx(ed + 17.0 * sig_half(e, delta), rel=1e-12, abs=1e-12)
    assert eq == pytest.approx(-17.0 * sig_half_slope(e, delta) * ed, rel=1e-12, abs=1e-12)
