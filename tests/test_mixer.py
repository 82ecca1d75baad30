"""Allocation (eq 5), the saturating mixer and the actuator models."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from smc_offboard.core.types import Command
from smc_offboard.model import allocation
from smc_offboard.model.actuators import IdealActuator, MotorActuator, make_actuator
from smc_offboard.model.mixer import mix

thrust = st.floats(0.0, 50.0)
torque = st.floats(-1.0, 1.0)


def top(v) -> float:
    return v.omega_max_rad_s**2


def hover_sq(v) -> float:
    return v.mass_kg * v.gravity_m_s2 / (4.0 * v.thrust_coeff_n_s2)


# ---------------------------------------------------------------------------------------------
# Allocation, eqs (1)-(5)
# ---------------------------------------------------------------------------------------------
def test_allocation_matrix_is_eq_5(vehicle):
    b, d, l = vehicle.thrust_coeff_n_s2, vehicle.drag_coeff_nm_s2, vehicle.arm_length_m
    expected = [[b, b, b, b], [b * l, 0, -b * l, 0], [0, -b * l, 0, b * l], [-d, d, -d, d]]
    assert_allclose(allocation.allocation_matrix(vehicle), expected)
    a = np.array(expected)
    sq = np.array([1.0e5, 2.0e5, 3.0e5, 4.0e5])
    assert_allclose(allocation.forward(tuple(sq), vehicle), a @ sq, rtol=1e-12)


@given(u=st.tuples(st.floats(-100, 100), torque, torque, torque))
def test_forward_of_inverse_is_identity(vehicle, u):
    """GIVEN any u = [T, tau] WHEN Omega_s = A^-1 u THEN A Omega_s = u."""
    assert_allclose(allocation.forward(allocation.inverse(u, vehicle), vehicle), u,
                    rtol=1e-9, atol=1e-12)


@given(sq=st.tuples(*[st.floats(0.0, 1.3e6)] * 4))
def test_inverse_of_forward_is_identity(vehicle, sq):
    assert_allclose(allocation.inverse(allocation.forward(sq, vehicle), vehicle), sq,
                    rtol=1e-9, atol=1e-6)


def test_rotor_speed_sum_is_signed_sum_of_errata_4():
    """W_G = -Omega_1 + Omega_2 - Omega_3 + Omega_4."""
    assert allocation.rotor_speed_sum((1.0, 4.0, 9.0, 16.0)) == pytest.approx(-1 + 2 - 3 + 4)


# ---------------------------------------------------------------------------------------------
# Mixer
# ---------------------------------------------------------------------------------------------
@given(sq=st.tuples(*[st.floats(1.0, 1.2e6)] * 4))
def test_mixer_returns_exactly_a_inverse_u_when_feasible(vehicle, sq):
    """GIVEN u = A Omega_s with every Omega_i^2 inside [0, Omega_max^2] WHEN mixed
    THEN the output is A^-1 u (= Omega_s) and the saturation flag is off."""
    u = allocation.forward(sq, vehicle)
    out = mix(*u, vehicle)
    assert not out.saturated
    assert out.omega_sq == allocation.inverse(u, vehicle)
    assert_allclose(out.omega_sq, sq, rtol=1e-9, atol=1e-6)


wild = st.floats(-1e6, 1e6, allow_nan=False)


@given(t=wild, tx=wild, ty=wild, tz=wild)
@settings(max_examples=300)
def test_mixer_output_always_within_motor_range(vehicle, t, tx, ty, tz):
    """GIVEN any (even huge or negative) thrust and torques THEN 0 <= Omega_i^2 <= Omega_max^2,
    and the flag says whether A^-1 u was outside that range."""
    out = mix(t, tx, ty, tz, vehicle)
    assert all(0.0 <= s <= top(vehicle) for s in out.omega_sq)
    ideal = allocation.inverse((t, tx, ty, tz), vehicle)
    assert out.saturated == (min(ideal) < 0.0 or max(ideal) > top(vehicle))


@pytest.mark.parametrize("t", [80.0, 49.5, 1.0, 0.0, -20.0])
@given(tx=st.floats(-0.6, 0.6), ty=st.floats(-0.6, 0.6))
def test_saturation_priority_roll_pitch_kept_exactly_thrust_gives(vehicle, t, tx, ty):
    """GIVEN a thrust outside what the motors can give together with the roll/pitch torques
    (which alone fit) WHEN mixed THEN forward(output) delivers tau_x, tau_y exactly and the
    thrust is the feasible one nearest to the demand."""
    ideal = allocation.inverse((t, tx, ty, 0.0), vehicle)
    if min(ideal) >= 0.0 and max(ideal) <= top(vehicle):
        return  # feasible: covered by the exact-inverse test
    out = mix(t, tx, ty, 0.0, vehicle)
    assert out.saturated
    got = allocation.forward(out.omega_sq, vehicle)
    assert_allclose(got[1:3], (tx, ty), rtol=1e-9, atol=1e-12)
    assert got[3] == pytest.approx(0.0, abs=1e-12)
    # the roll/pitch differential: rp = A^-1 (0, tx, ty, 0); collective c must keep c + rp_i in
    # [0, top], so the nearest feasible thrust is 4 b clamp(T / 4b, -min rp, top - max rp)
    rp = allocation.inverse((0.0, tx, ty, 0.0), vehicle)
    b = vehicle.thrust_coeff_n_s2
    c = min(max(t / (4 * b), -min(rp)), top(vehicle) - max(rp))
    assert got[0] == pytest.approx(4 * b * c, rel=1e-9)
    assert (got[0] < t) if t > 10 else (got[0] > t)


def test_saturation_priority_yaw_last_with_bounded_thrust_change(vehicle):
    """GIVEN hover thrust, roll/pitch torques that fit and a yaw torque far beyond the motors
    WHEN mixed THEN roll and pitch are delivered exactly, yaw keeps its sign but is cut down,
    and the collective thrust moves by at most 15 % of full scale to make room for it."""
    t = vehicle.mass_kg * vehicle.gravity_m_s2
    full_scale = 4 * vehicle.thrust_coeff_n_s2 * top(vehicle)
    for tz in (2.0, -2.0):
        out = mix(t, 0.5, -0.2, tz, vehicle)
        got = allocation.forward(out.omega_sq, vehicle)
        assert out.saturated
        assert_allclose(got[1:3], (0.5, -0.2), rtol=1e-9)
        assert 0.0 < got[3] / tz < 1.0
        assert abs(got[0] - t) <= 0.15 * full_scale * (1 + 1e-9)


def test_yaw_fits_without_thrust_change_when_it_can(vehicle):
    """GIVEN thrust above the motors and a small yaw torque WHEN mixed THEN the yaw is delivered
    whole and the collective stays where roll/pitch alone put it."""
    out_no_yaw = mix(60.0, 0.1, 0.0, 0.0, vehicle)
    out = mix(60.0, 0.1, 0.0, 0.01, vehicle)
    got = allocation.forward(out.omega_sq, vehicle)
    assert got[3] == pytest.approx(0.01, rel=1e-6)
    assert got[0] == pytest.approx(allocation.forward(out_no_yaw.omega_sq, vehicle)[0], rel=1e-3)


finite = st.floats(allow_nan=False, allow_infinity=False)


@given(t=finite, tx=finite, ty=finite, tz=finite)
@settings(max_examples=300)
def test_mixer_output_within_range_for_every_finite_input(vehicle, t, tx, ty, tz):
    """0 <= Omega^2 <= Omega_max^2 for any finite (T, tau), up to 1e308 (no inf * 0 = NaN)."""
    out = mix(t, tx, ty, tz, vehicle)
    assert all(0.0 <= s <= top(vehicle) for s in out.omega_sq), out


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_mixer_refuses_non_finite_demand(vehicle, bad):
    with pytest.raises(ValueError, match="non-finite"):
        mix(10.0, bad, 0.0, 0.0, vehicle)


def test_saturation_roll_pitch_beyond_range_are_scaled_keeping_direction(vehicle):
    """GIVEN roll/pitch torques whose differential alone exceeds the motor range WHEN mixed
    THEN they are scaled by one common factor (direction kept), the rotors span the whole
    range, and at most the demanded yaw (same sign) is added."""
    out = mix(20.0, 6.0, -3.0, 0.1, vehicle)
    got = allocation.forward(out.omega_sq, vehicle)
    assert out.saturated
    assert got[1] / got[2] == pytest.approx(6.0 / -3.0, rel=1e-9)
    assert 0.0 < got[1] < 6.0
    assert max(out.omega_sq) - min(out.omega_sq) == pytest.approx(top(vehicle), rel=1e-9)
    assert 0.0 <= got[3] <= 0.1 + 1e-12


# ---------------------------------------------------------------------------------------------
# Actuators
# ---------------------------------------------------------------------------------------------
def test_motor_lag_step_response_follows_one_minus_exp(vehicle):
    """GIVEN motors with lag tau = 50 ms at hover WHEN the thrust command steps up (feasible)
    THEN each Omega_i(t) = Omega_1 + (Omega_0 - Omega_1) e^(-t/tau) at the sample times and the
    applied thrust is b sum Omega_i^2."""
    tau, dt = 0.05, 1e-3
    v = dataclasses.replace(vehicle, motor_time_constant_s=tau)
    act = MotorActuator(v)
    w0 = math.sqrt(hover_sq(v))
    act.reset((w0 * w0,) * 4)
    t_cmd = 1.4 * v.mass_kg * v.gravity_m_s2
    w1 = math.sqrt(t_cmd / (4 * v.thrust_coeff_n_s2))
    for k in range(1, 601):
        u = act.apply(Command(t_cmd, (0.0, 0.0, 0.0)), dt)
        expected_w = w1 + (w0 - w1) * math.exp(-k * dt / tau)
        assert_allclose(np.sqrt(act.omega_sq), [expected_w] * 4, rtol=1e-12)
        assert u.thrust_n == pytest.approx(4 * v.thrust_coeff_n_s2 * expected_w**2, rel=1e-12)
        assert u.torque_x_nm == pytest.approx(0.0, abs=1e-12)
    assert u.thrust_n == pytest.approx(t_cmd, rel=1e-4)  # 12 tau later: within e^-12


@given(t=st.floats(-20, 80), tx=torque, ty=torque, tz=st.floats(-0.5, 0.5))
def test_motors_without_lag_apply_exactly_the_mixed_command(vehicle, t, tx, ty, tz):
    """GIVEN tau = 0 THEN the applied (T, tau) is A times the mixer's output, W_G its signed
    rotor-speed sum; and when feasible, the command itself."""
    assert vehicle.motor_time_constant_s == 0.0
    act = make_actuator("motors", vehicle)
    act.reset((hover_sq(vehicle),) * 4)
    u = act.apply(Command(t, (tx, ty, tz)), 1e-3)
    m = mix(t, tx, ty, tz, vehicle)
    assert_allclose((u.thrust_n, u.torque_x_nm, u.torque_y_nm, u.torque_z_nm),
                    allocation.forward(m.omega_sq, vehicle), rtol=1e-9, atol=1e-12)
    assert u.rotor_speed_sum_rad_s == pytest.approx(allocation.rotor_speed_sum(m.omega_sq))
    assert act.saturated == m.saturated
    if not m.saturated:
        assert_allclose((u.thrust_n, u.torque_x_nm, u.torque_y_nm, u.torque_z_nm),
                        (t, tx, ty, tz), rtol=1e-9, atol=1e-12)


def test_ideal_actuator_applies_unsaturated_command_and_flags_it(vehicle):
    """GIVEN the ideal actuator WHEN asked for 200 N (4x the motors) THEN the plant gets 200 N
    and the flag says the motors could not have given it."""
    act = IdealActuator(vehicle)
    u = act.apply(Command(200.0, (0.1, -0.2, 0.01)), 1e-3)
    assert (u.thrust_n, u.torque_x_nm, u.torque_y_nm, u.torque_z_nm) == (200.0, 0.1, -0.2, 0.01)
    assert act.saturated
    u = act.apply(Command(13.0, (0.0, 0.0, 0.0)), 1e-3)
    assert not act.saturated and u.rotor_speed_sum_rad_s == pytest.approx(0.0, abs=1e-9)
