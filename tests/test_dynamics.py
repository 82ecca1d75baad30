"""The plant of eqs (1)-(25) with the errata fixed, against closed forms and invariants.

Expected values are derived here from the paper (with ``errata.md``), never copied from a run.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from smc_offboard.core.params import PulseDisturbance
from smc_offboard.model import allocation
from smc_offboard.model.dynamics import (
    FIRST_CHANNEL_EQ,
    STATE_NAMES,
    PlantConstants,
    PlantInput,
    derivatives,
    euler_rates,
    from_vehicle_state,
    rotation,
    to_vehicle_state,
)
from smc_offboard.model.integrator import rk4_step
from smc_offboard.sim.disturbances import make_disturbance

angle = st.floats(-math.pi, math.pi, allow_nan=False)
tilt = st.floats(-1.2, 1.2, allow_nan=False)  # |theta| < pi/2: (23)-(25) are singular there
speed = st.floats(-5.0, 5.0, allow_nan=False)
rate = st.floats(-3.0, 3.0, allow_nan=False)


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def hover_input(v) -> PlantInput:
    return PlantInput(v.mass_kg * v.gravity_m_s2, 0.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------------------------------------
# Equilibria and closed-form motions
# ---------------------------------------------------------------------------------------------
@given(x=speed, y=speed, z=speed, psi=angle)
def test_hover_equilibrium_given_omega_sq_mg_over_4b_then_state_derivative_is_zero(
        vehicle, x, y, z, psi):
    """GIVEN every rotor at Omega^2 = m g / (4 b), level, at rest (any position and yaw)
    WHEN u = A Omega_s (eq 5) is applied THEN T = m g, tau = 0, W_G = 0 and x' = 0."""
    v = vehicle
    sq = v.mass_kg * v.gravity_m_s2 / (4.0 * v.thrust_coeff_n_s2)
    u = allocation.forward((sq,) * 4, v)
    assert_allclose(u, (v.mass_kg * v.gravity_m_s2, 0.0, 0.0, 0.0), atol=1e-12)
    wg = allocation.rotor_speed_sum((sq,) * 4)
    assert wg == 0.0
    assert v.hover_omega_rad_s == pytest.approx(math.sqrt(sq))
    xdot = derivatives((x, y, z, 0, 0, 0, 0, 0, 0, 0, 0, psi), PlantInput(*u, wg),
                       PlantConstants.of(v))
    assert_allclose(xdot, np.zeros(12), atol=1e-12)


@pytest.mark.parametrize("psi", [0.0, 0.7, -2.5])
def test_free_fall_given_zero_thrust_from_rest_then_z_is_z0_minus_half_g_t2(vehicle, psi):
    """GIVEN T = 0, tau = 0, level, at rest at z0 WHEN integrated with RK4 for 2 s at 1 ms
    THEN z(t) = z0 - g t^2 / 2, w = -g t, x, y and the attitude do not move."""
    c = PlantConstants.of(vehicle)
    g = vehicle.gravity_m_s2
    u = PlantInput(0.0, 0.0, 0.0, 0.0, 0.0)
    x = (0.3, -0.4, 10.0, 0, 0, 0, 0, 0, 0, 0, 0, psi)
    h, n = 1e-3, 2000
    zs = []
    for k in range(n):
        x = rk4_step(lambda t, s: derivatives(s, u, c), k * h, x, h)
        zs.append(x[2])
    t = h * np.arange(1, n + 1)
    assert_allclose(zs, 10.0 - 0.5 * g * t**2, atol=1e-9)
    assert_allclose(x[5], -g * n * h, atol=1e-9)
    assert_allclose(x[:2], (0.3, -0.4), atol=1e-12)
    assert_allclose(x[6:], (0, 0, 0, 0, 0, psi), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Kinematics: R of eq (6), Euler rates (23)-(25)
# ---------------------------------------------------------------------------------------------
@given(phi=angle, theta=angle, psi=angle)
def test_rotation_is_orthonormal_with_det_one_and_equals_zyx_product(phi, theta, psi):
    """GIVEN any ZYX Euler angles THEN R of eq (6) is in SO(3) and equals Rz(psi) Ry(theta)
    Rx(phi) (body FLU -> world ENU)."""
    r = np.array(rotation(phi, theta, psi))
    assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
    assert_allclose(r, rz(psi) @ ry(theta) @ rx(phi), atol=1e-12)


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def quat_of_euler(phi, theta, psi):
    def axis(i, a):
        q = [math.cos(a / 2), 0.0, 0.0, 0.0]
        q[i] = math.sin(a / 2)
        return tuple(q)
    return quat_mul(quat_mul(axis(3, psi), axis(2, theta)), axis(1, phi))


def quat_to_matrix(q):
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _constant_rates(t):
    return (0.4, -0.3, 0.8)


def _varying_rates(t):
    return (0.5 * math.sin(2.0 * t), 0.3 * math.cos(1.3 * t), 0.6 - 0.4 * t)


@pytest.mark.parametrize("omega", [_constant_rates, _varying_rates], ids=["constant", "varying"])
def test_euler_rate_kinematics_agree_with_quaternion_integration_of_body_rates(omega):
    """GIVEN body rates omega(t) (constant, or time-varying) WHEN the Euler angles are integrated
    with (23)-(25) and, separately, a quaternion with q' = q (x) (0, omega) / 2 (both RK4,
    1 ms, 2 s) THEN both give the same attitude R."""
    e0 = (0.2, -0.3, 1.0)
    euler, q = e0, quat_of_euler(*e0)
    h = 1e-3
    for k in range(2000):
        euler = rk4_step(lambda t, e: euler_rates(e, omega(t)), k * h, euler, h)
        q = rk4_step(lambda t, qq: tuple(0.5 * c for c in quat_mul(qq, (0.0, *omega(t)))),
                     k * h, q, h)
    assert_allclose(np.array(rotation(*euler)), quat_to_matrix(q), atol=1e-9)
    # and the attitude did move (the test is not vacuous)
    assert np.linalg.norm(np.array(rotation(*euler)) - np.array(rotation(*e0))) > 0.5


@given(phi=angle, theta=tilt, P=rate, Q=rate, R=rate)
def test_euler_rates_in_derivatives_match_eqs_23_to_25(vehicle, phi, theta, P, Q, R):
    """GIVEN any attitude and body rates THEN channels 23-25 of the plant are eqs (23)-(25)
    with erratum 1 (first row [1, s_phi t_theta, c_phi t_theta])."""
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    expected = (P + Q * sf * tt + R * cf * tt, Q * cf - R * sf, Q * sf / ct + R * cf / ct)
    x = (0, 0, 0, 0, 0, 0, P, Q, R, phi, theta, 0.3)
    xdot = derivatives(x, hover_input(vehicle), PlantConstants.of(vehicle))
    assert_allclose(xdot[9:], expected, rtol=1e-12, atol=1e-12)
    assert_allclose(euler_rates((phi, theta, 0.3), (P, Q, R)), expected, rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Actuation: torque signs per motor, eq (2)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("rotor", "expected_signs"), [
    (0, (+1, 0, -1)),  # Omega_1: +tau_x, -tau_z
    (1, (0, -1, +1)),  # Omega_2: -tau_y, +tau_z
    (2, (-1, 0, -1)),  # Omega_3: -tau_x, -tau_z
    (3, (0, +1, +1)),  # Omega_4: +tau_y, +tau_z
])
def test_torque_sign_per_motor_given_one_rotor_raised_above_hover(vehicle, rotor,
                                                                  expected_signs):
    """GIVEN hover WHEN only rotor i speeds up THEN tau has the signs of eq (2) and the body
    angular acceleration (20)-(22) follows them."""
    v = vehicle
    sq = [v.mass_kg * v.gravity_m_s2 / (4.0 * v.thrust_coeff_n_s2)] * 4
    base = allocation.forward(tuple(sq), v)
    sq[rotor] *= 1.1
    u = allocation.forward(tuple(sq), v)
    dtau = np.subtract(u[1:], base[1:])
    assert tuple(int(s) for s in np.sign(np.round(dtau, 12))) == expected_signs
    assert u[0] > base[0]  # and more thrust
    xdot = derivatives((0,) * 12, PlantInput(*u, 0.0), PlantConstants.of(v))
    assert tuple(int(s) for s in np.sign(np.round(xdot[6:9], 9))) == expected_signs


# ---------------------------------------------------------------------------------------------
# Rotational dynamics (20)-(22): gyroscopic sign (erratum 4), eq (21) divides by Iyy (erratum 3)
# ---------------------------------------------------------------------------------------------
def _asymmetric(v):
    return dataclasses.replace(v, ixx_kg_m2=0.011, iyy_kg_m2=0.017, izz_kg_m2=0.029)


@given(P=rate, Q=rate, R=rate, wg1=st.floats(-500, 500), wg2=st.floats(-500, 500))
def test_gyroscopic_term_sign_pinned_as_errata_4(vehicle, P, Q, R, wg1, wg2):
    """GIVEN two derivative calls that differ only in W_G (Ixx != Iyy)
    THEN Delta P' = -(I_zzm / Ixx) Q Delta W_G and Delta Q' = +(I_zzm / Iyy) P Delta W_G,
    Delta R' = 0 and nothing else changes (errata 4: the term is -omega x h, h = I_zzm W_G e_z)."""
    v = _asymmetric(vehicle)
    c = PlantConstants.of(v)
    x = (0.1, 0.2, 3.0, 0.5, -0.2, 0.1, P, Q, R, 0.1, -0.2, 0.4)
    a = derivatives(x, PlantInput(12.0, 0.01, -0.02, 0.003, wg1), c)
    b = derivatives(x, PlantInput(12.0, 0.01, -0.02, 0.003, wg2), c)
    diff = np.subtract(b, a)
    izzm, dwg = v.rotor_inertia_kg_m2, wg2 - wg1
    expected = np.zeros(12)
    expected[6] = -izzm / v.ixx_kg_m2 * Q * dwg
    expected[7] = +izzm / v.iyy_kg_m2 * P * dwg
    assert_allclose(diff, expected, atol=1e-12)


def test_gyroscopic_term_is_minus_omega_cross_h(vehicle):
    """GIVEN P = 1, Q = 0 and W_G > 0 THEN only Q' gets the gyroscopic term, with + sign;
    GIVEN P = 0, Q = 1 THEN only P' gets it, with - sign (the paper prints both negative)."""
    v = _asymmetric(vehicle)
    c = PlantConstants.of(v)
    u = PlantInput(0.0, 0.0, 0.0, 0.0, 100.0)
    d1 = derivatives((0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0), u, c)
    d2 = derivatives((0, 0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0), u, c)
    assert d1[6] == 0.0 and d1[7] == pytest.approx(v.rotor_inertia_kg_m2 * 100.0 / v.iyy_kg_m2)
    assert d2[7] == 0.0 and d2[6] == pytest.approx(-v.rotor_inertia_kg_m2 * 100.0 / v.ixx_kg_m2)


@given(P=rate, Q=rate, R=rate, tx=st.floats(-1, 1), ty=st.floats(-1, 1), tz=st.floats(-1, 1))
def test_rotational_dynamics_are_euler_equations_with_eq21_over_iyy(vehicle, P, Q, R, tx, ty,
                                                                   tz):
    """GIVEN Ixx != Iyy != Izz and W_G = 0 THEN (P', Q', R') = J^-1 (tau - omega x J omega):
    in particular Q' = (Izz - Ixx)/Iyy P R + tau_y / Iyy (erratum 3, not / Ixx)."""
    v = _asymmetric(vehicle)
    J = np.diag([v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2])
    w = np.array([P, Q, R])
    expected = np.linalg.solve(J, np.array([tx, ty, tz]) - np.cross(w, J @ w))
    xdot = derivatives((0, 0, 0, 0, 0, 0, P, Q, R, 0, 0, 0), PlantInput(0.0, tx, ty, tz, 0.0),
                       PlantConstants.of(v))
    assert_allclose(xdot[6:9], expected, rtol=1e-10, atol=1e-12)
    assert xdot[7] == pytest.approx((v.izz_kg_m2 - v.ixx_kg_m2) / v.iyy_kg_m2 * P * R
                                    + ty / v.iyy_kg_m2, abs=1e-10)


# ---------------------------------------------------------------------------------------------
# Translational dynamics: gravity (erratum 2), z'' of (35)-(36)
# ---------------------------------------------------------------------------------------------
@given(phi=angle, theta=angle, psi=angle)
def test_body_gravity_is_r_transpose_times_minus_mg(vehicle, phi, theta, psi):
    """GIVEN T = 0, at rest, not rotating THEN m (u', v', w') = R^T [0, 0, -m g] (erratum 2)."""
    r = np.array(rotation(phi, theta, psi))
    xdot = derivatives((0, 0, 0, 0, 0, 0, 0, 0, 0, phi, theta, psi),
                       PlantInput(0.0, 0.0, 0.0, 0.0, 0.0), PlantConstants.of(vehicle))
    assert_allclose(xdot[3:6], r.T @ np.array([0.0, 0.0, -vehicle.gravity_m_s2]), atol=1e-12)


state_strategy = st.tuples(speed, speed, speed, speed, speed, speed, rate, rate, rate, angle,
                           tilt, angle)


@given(x=state_strategy, thrust=st.floats(0.0, 50.0))
@settings(max_examples=200)
def test_z_double_dot_from_literal_35_equals_cphi_ctheta_thrust_over_m_minus_g(vehicle, x, thrust):
    """GIVEN a random state and thrust WHEN z'' is built literally by (35) (product rule on (16))
    from the plant's u', v', w', phi', theta' THEN z'' = c_phi c_theta T / m - g (errata)."""
    v = vehicle
    xdot = derivatives(x, PlantInput(thrust, 0.02, -0.01, 0.005, 30.0), PlantConstants.of(v))
    _, _, _, uu, vv, ww, _, _, _, phi, th, _ = x
    ud, vd, wd = xdot[3:6]
    phid, thd = xdot[9], xdot[10]
    sf, cf, s_t, c_t = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    zdd_35 = (-c_t * thd * uu - s_t * ud - sf * s_t * thd * vv + cf * c_t * phid * vv
              + sf * c_t * vd - cf * s_t * thd * ww - sf * c_t * phid * ww + cf * c_t * wd)
    # (36): the same with A1 = c_theta s_phi, A2 = c_theta c_phi and w' of (19) substituted
    A1, A2 = c_t * sf, c_t * cf
    A1d = -s_t * thd * sf + c_t * cf * phid
    A2d = -s_t * thd * cf - c_t * sf * phid
    P, Q = x[6], x[7]
    zdd_36 = (-c_t * thd * uu - s_t * ud + A1d * vv + A1 * vd + A2d * ww
              + A2 * (Q * uu - P * vv - v.gravity_m_s2 * A2 + thrust / v.mass_kg))
    expected = cf * c_t * thrust / v.mass_kg - v.gravity_m_s2
    assert zdd_35 == pytest.approx(expected, abs=1e-9)
    assert zdd_36 == pytest.approx(expected, abs=1e-9)


@given(x=state_strategy, thrust=st.floats(0.0, 50.0))
def test_world_acceleration_is_r_ez_thrust_over_m_minus_g(vehicle, x, thrust):
    """GIVEN a random state WHEN the world acceleration is d/dt (R v) = R (omega x v + v')
    THEN it is R e_z T / m - g e_z (Newton in the world frame: no fictitious forces)."""
    xdot = derivatives(x, PlantInput(thrust, 0.0, 0.0, 0.0, 0.0), PlantConstants.of(vehicle))
    r = np.array(rotation(*x[9:12]))
    acc = r @ (skew(np.array(x[6:9])) @ np.array(x[3:6]) + np.array(xdot[3:6]))
    expected = r @ np.array([0, 0, thrust / vehicle.mass_kg]) - [0, 0, vehicle.gravity_m_s2]
    assert_allclose(acc, expected, atol=1e-9)
    assert_allclose(xdot[0:3], r @ np.array(x[3:6]), atol=1e-12)  # (14)-(16): x' = R v


@given(x=state_strategy, t=st.floats(0, 100))
def test_velocity_round_trip_through_vehicle_state(x, t):
    """GIVEN a plant state WHEN it goes to_vehicle_state and back THEN it is unchanged, and
    the world velocity is R v (eqs 14-16)."""
    s = to_vehicle_state(t, x)
    assert s.t_s == t
    r = np.array(rotation(*x[9:12]))
    assert_allclose(s.vel_enu_m_s, r @ np.array(x[3:6]), atol=1e-12)
    assert_allclose(from_vehicle_state(s), x, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Disturbance channels: index = paper equation number - 14
# ---------------------------------------------------------------------------------------------
PAPER_STATE_OF_EQ = {14: "x", 15: "y", 16: "z", 17: "u", 18: "v", 19: "w", 20: "P", 21: "Q",
                     22: "R", 23: "phi", 24: "theta", 25: "psi"}


@pytest.mark.parametrize("eq", range(14, 26))
def test_disturbance_on_eq_n_enters_state_index_n_minus_14(vehicle, eq):
    """GIVEN a pulse of 0.7 on paper channel (eq) WHEN evaluated inside the pulse THEN exactly
    state index eq - 14 (the state whose derivative eq gives) gets +0.7."""
    assert FIRST_CHANNEL_EQ == 14
    assert STATE_NAMES[eq - 14] == PAPER_STATE_OF_EQ[eq]
    dist = make_disturbance([PulseDisturbance("pulse", 0.7, 0.0, 1.0, (eq,))])
    d = dist(0.5)
    expected = np.zeros(12)
    expected[eq - 14] = 0.7
    assert_allclose(d, expected)
    assert_allclose(dist(1.0), np.zeros(12))  # d3 = s(t) - s(t - 1): off at t = 1
    c = PlantConstants.of(vehicle)
    x = (0.0, 0.0, 1.0, 0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0.1, 0.2, 0.3)
    u = hover_input(vehicle)
    assert_allclose(np.subtract(derivatives(x, u, c, d), derivatives(x, u, c)), expected,
                    atol=1e-15)
