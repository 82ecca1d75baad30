"""``sosmc_hw`` (eqs H1-H17 of :mod:`smc_offboard.control.sosmc_hw`): at-reference and sign
cases, the actuator envelope for any state, the robust differentiator against the backward
difference, anti-windup, finite-time reaching, disturbance rejection and flight at 50 Hz..1 kHz.

Closed loops run ``simulate`` as the brief measures it: real motors, 250 Hz (decimation 4 of the
1 ms plant) and Euler rates from a backward difference of the attitude.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from smc_offboard.analysis.metrics import compute_metrics
from smc_offboard.control import make_controller
from smc_offboard.control.flatmap import flat_attitude
from smc_offboard.control.observers import RobustDifferentiator, TranslationObserver
from smc_offboard.control.saturation import limit_command
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.control.super_twisting import SuperTwisting
from smc_offboard.core import params
from smc_offboard.core.types import Reference, VehicleState
from smc_offboard.model import allocation
from smc_offboard.model.mixer import mix
from smc_offboard.sim.estimation import EulerRateDifferentiator
from smc_offboard.sim.loop import simulate

TS = 0.004  # 250 Hz


@pytest.fixture()
def hw(vehicle, position_loop) -> HardwareSOSMC:
    c = make_controller("sosmc_hw", params.load_gains("sosmc_hw"), vehicle, position_loop)
    assert isinstance(c, HardwareSOSMC)
    return c


def hover_ref(pos=(1.0, -2.0, 3.0), yaw=0.4) -> Reference:
    return Reference(pos, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), yaw)


def state(pos=(1.0, -2.0, 3.0), vel=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.4),
          rates=(0.0, 0.0, 0.0), t=0.0) -> VehicleState:
    return VehicleState(t, pos, vel, euler, rates)


def inside_envelope(cmd, vehicle) -> bool:
    """The mixer applies A^-1 u unchanged: 0 <= Omega_i^2 <= Omega_max^2 (no desaturation)."""
    return not mix(cmd.thrust_n, *cmd.torque_flu_nm, vehicle).saturated


@functools.cache
def run(scenario: str, controller: str = "sosmc_hw", duration_s: float | None = None,
        decimation: int = 4):
    sc = params.load_scenario(scenario)
    if duration_s is not None:
        sc = dataclasses.replace(sc, duration_s=duration_s)
    return simulate(sc, controller, params.load_gains(controller), params.load_vehicle(),
                    params.load_position_loop(), actuator="motors", decimation=decimation,
                    euler_rates="differentiated").history


# ---------------------------------------------------------------------------------------------
# At the reference, signs, status
# ---------------------------------------------------------------------------------------------
def test_at_reference_the_command_is_hover_and_every_status_field_is_zero(hw, vehicle):
    """GIVEN the vehicle exactly on a hover reference (e = e' = 0 on every channel: sig' and
    sgn are singular there) WHEN updated 20 times THEN each command is finite, T = m g,
    tau = 0, sigma = u_eq = u_sw = 0, the attitude reference is (0, 0, yaw) and the rate
    command is 0."""
    for k in range(20):
        cmd, status = hw.update(k * TS, state(t=k * TS), hover_ref(), TS)
        assert all(math.isfinite(x) for x in (cmd.thrust_n, *cmd.torque_flu_nm))
        assert cmd.thrust_n == pytest.approx(vehicle.mass_kg * vehicle.gravity_m_s2, rel=1e-12)
        assert_allclose(cmd.torque_flu_nm, (0.0, 0.0, 0.0), atol=1e-12)
        for field in (status.sigma, status.error, status.error_rate, status.u_eq, status.u_sw):
            assert_allclose(field, (0.0, 0.0, 0.0, 0.0), atol=1e-12)
        assert_allclose(status.attitude_ref_rad, (0.0, 0.0, 0.4), atol=1e-12)
        assert_allclose(status.body_rate_des_flu_rad_s, (0.0, 0.0, 0.0), atol=1e-12)


def test_at_reference_on_a_tilted_flat_attitude_thrust_is_mg_over_cphi_ctheta(hw, vehicle):
    """GIVEN a reference accelerating sideways and the vehicle at its position, velocity and
    flat attitude (the command filter starts at the measured attitude) THEN e = 0,
    T = m (g + z''_ref) / (c_phi c_theta) and tau = 0."""
    acc = (2.0, -1.0, 0.5)
    ref = Reference((0.0, 0.0, 2.0), (0.3, 0.2, 0.1), acc, 0.3)
    phi, th = flat_attitude(*acc, 0.3, vehicle.gravity_m_s2)
    cmd, status = hw.update(0.0, state((0.0, 0.0, 2.0), (0.3, 0.2, 0.1), (phi, th, 0.3)), ref,
                            TS)
    assert_allclose(status.error, (0, 0, 0, 0), atol=1e-12)
    expected = vehicle.mass_kg * (vehicle.gravity_m_s2 + acc[2]) / (math.cos(phi) * math.cos(th))
    assert cmd.thrust_n == pytest.approx(expected, rel=1e-12)
    assert_allclose(cmd.torque_flu_nm, (0.0, 0.0, 0.0), atol=1e-12)


@pytest.mark.parametrize("dz", [-0.5, -0.01])
def test_sign_below_the_reference_more_than_hover_thrust_above_less(hw, vehicle, dz):
    """GIVEN the vehicle below (above) a hover reference, at rest, level THEN T > m g (< m g)."""
    mg = vehicle.mass_kg * vehicle.gravity_m_s2
    cmd, _ = hw.update(0.0, state(pos=(1.0, -2.0, 3.0 + dz)), hover_ref(), TS)
    assert cmd.thrust_n > mg
    hw.reset()
    cmd, _ = hw.update(0.0, state(pos=(1.0, -2.0, 3.0 - dz)), hover_ref(), TS)
    assert cmd.thrust_n < mg


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["roll", "pitch", "yaw"])
@pytest.mark.parametrize("err", [0.1, -0.1])
def test_sign_attitude_error_gives_the_largest_opposing_torque(hw, axis, err):
    """GIVEN hover, at rest, one Euler angle off by err THEN that axis' torque opposes err and
    is the largest."""
    euler = [0.0, 0.0, 0.4]
    euler[axis] += err
    cmd, _ = hw.update(0.0, state(euler=tuple(euler)), hover_ref(), TS)
    tau = cmd.torque_flu_nm
    assert np.sign(tau[axis]) == -np.sign(err)
    assert abs(tau[axis]) == max(abs(v) for v in tau)


def test_a_non_finite_state_holds_the_last_command_and_leaves_the_state(hw):
    """GIVEN one good update WHEN a state with a NaN arrives THEN the command is the last one
    and the next good update is as if the NaN never came."""
    cmd0, _ = hw.update(0.0, state(pos=(1.0, -2.0, 2.9)), hover_ref(), TS)
    bad = state(pos=(1.0, math.nan, 2.9), t=TS)
    cmd1, _ = hw.update(TS, bad, hover_ref(), TS)
    assert cmd1 == cmd0
    cmd2, _ = hw.update(2 * TS, state(pos=(1.0, -2.0, 2.9), t=2 * TS), hover_ref(), 2 * TS)
    ref_c = make_controller("sosmc_hw", hw.gains, hw.vehicle, params.load_position_loop())
    ref_c.update(0.0, state(pos=(1.0, -2.0, 2.9)), hover_ref(), TS)
    cmd_ref, _ = ref_c.update(2 * TS, state(pos=(1.0, -2.0, 2.9), t=2 * TS), hover_ref(), 2 * TS)
    assert cmd2 == cmd_ref


# ---------------------------------------------------------------------------------------------
# Actuator envelope (H7-H8)
# ---------------------------------------------------------------------------------------------
big = st.floats(-1e3, 1e3)
vec = st.tuples(big, big, big)


@given(pos=vec, vel=vec, euler=st.tuples(st.floats(-3.1, 3.1), st.floats(-1.56, 1.56),
                                         st.floats(-3.1, 3.1)),
       rates=st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50)),
       ref_acc=st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(-30, 30)),
       steps=st.integers(1, 4), dt=st.sampled_from([0.001, 0.004, 0.02]))
@settings(max_examples=150, deadline=None)
def test_commands_are_inside_thrust_range_and_mixer_envelope_for_any_state(
        vehicle, position_loop, pos, vel, euler, rates, ref_acc, steps, dt):
    """GIVEN random, extreme states and references (positions off by up to 1 km, 1 km/s,
    any attitude short of theta = +-pi/2, 50 rad/s) held for 1-4 steps at 1-20 ms THEN every
    command is finite, T is in [f_lo T_max, f_hi T_max] inside [0, T_max], and the torques
    are inside the mixer's envelope at that T (the mixer does not desaturate)."""
    c = make_controller("sosmc_hw", params.load_gains("sosmc_hw"), vehicle, position_loop)
    g = c.gains
    ref = Reference((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), ref_acc, 0.3, 1.0, -2.0)
    t_max = vehicle.max_thrust_n
    for k in range(steps):
        cmd, _ = c.update(k * dt, VehicleState(k * dt, pos, vel, euler, rates), ref, dt)
        assert all(math.isfinite(x) for x in (cmd.thrust_n, *cmd.torque_flu_nm))
        assert g.thrust_min_frac * t_max <= cmd.thrust_n <= g.thrust_max_frac * t_max
        assert inside_envelope(cmd, vehicle)


@given(thrust=st.floats(0.0, 49.0), tau=st.tuples(st.floats(-5, 5), st.floats(-5, 5),
                                                  st.floats(-1, 1)))
@settings(max_examples=200, deadline=None)
def test_limit_command_is_identity_inside_the_envelope_and_inside_it_otherwise(
        vehicle, thrust, tau):
    """GIVEN any T in [0, T_max) and torques WHEN limited (H7-H8, no yaw reserve) THEN the
    result is inside the envelope, T is unchanged, and a request already inside the
    envelope with room to spare is returned unchanged."""
    thrust = min(thrust, 0.999 * vehicle.max_thrust_n)
    out = limit_command(thrust, tau, vehicle, 0.0)
    assert out.thrust_n == thrust
    assert inside_envelope(out, vehicle)
    half = tuple(0.5 * x for x in out.torque_flu_nm)  # strictly inside: unchanged
    assert_allclose(limit_command(thrust, half, vehicle, 0.0).torque_flu_nm, half, rtol=1e-12)


def test_yaw_is_limited_last_and_roll_pitch_keep_their_torque(vehicle):
    """GIVEN hover thrust, moderate roll/pitch torques and a yaw demand 10x the yaw authority
    THEN roll and pitch are unchanged and yaw sits at its bound (the mixer's priority)."""
    mg = vehicle.mass_kg * vehicle.gravity_m_s2
    out = limit_command(mg, (0.2, -0.1, 5.0), vehicle, 0.2)
    assert out.torque_flu_nm[:2] == (0.2, -0.1)
    assert 0.0 < out.torque_flu_nm[2] < 5.0
    omega_sq = allocation.inverse((mg, *out.torque_flu_nm), vehicle)
    assert min(omega_sq) == pytest.approx(0.0, abs=1e-6 * vehicle.omega_max_rad_s**2)


# ---------------------------------------------------------------------------------------------
# Super-twisting (H4-H6) and anti-windup
# ---------------------------------------------------------------------------------------------
def test_super_twisting_gains_are_levants_and_the_control_is_continuous():
    """GIVEN L = 9 THEN k1 = 1.5 sqrt(L) = 4.5, k2 = 1.1 L = 9.9, and with eps = 0 the control
    -k1 |sigma|^1/2 sgn(sigma) + v changes by at most k1 sqrt(|d sigma|) for a step d sigma
    (continuous at sigma = 0, unlike -beta sgn(sigma))."""
    sta = SuperTwisting(9.0, 1.5, 1.1, 0.0, 10.0)
    assert (sta.k1, sta.k2) == pytest.approx((4.5, 9.9))
    for ds in (1e-2, 1e-4, 1e-8):
        jump = abs(sta.control(ds, 0.0) - sta.control(-ds, 0.0))
        assert jump == pytest.approx(2 * 4.5 * math.sqrt(ds))


def test_super_twisting_rejects_a_lipschitz_disturbance_exactly_in_finite_time():
    """GIVEN sigma' = u + d, d = 2 sin(t) + 1 (|d'| <= 2 < L = 4), sigma(0) = 1, at 0.1 ms
    WHEN the STA runs (eps = 0) THEN after 3 s |sigma| <= 1e-5 and v = -d to 1e-2 (the
    integral is the disturbance estimate)."""
    sta = SuperTwisting(4.0, 1.5, 1.1, 0.0, 10.0)
    h, sigma = 1e-4, 1.0
    for k in range(60000):
        t = k * h
        u = sta.control(sigma, 0.0)
        sta.integrate(sigma, 0.0, h, 0.0)
        sigma += h * (u + 2.0 * math.sin(t) + 1.0)
        if t > 3.0:
            assert abs(sigma) <= 1e-5
    assert sta.v == pytest.approx(-(2.0 * math.sin(60000 * h) + 1.0), abs=1e-2)


def test_thrust_at_its_limit_does_not_wind_the_integral_up(hw):
    """GIVEN the vehicle 0.5 m below a reference that accelerates upwards at 50 m/s^2 (so the
    thrust demand exceeds f_hi T_max whatever the feedback does) WHEN updated 200 times THEN T
    stays at its upper bound, the z channel reports itself limited and the z integral, which
    sigma < 0 would push up, never grows (H6)."""
    t_hi = hw.thrust_range[1]
    ref = Reference((1.0, -2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 50.0), 0.4)
    v_prev = hw.sta[0].v
    for k in range(200):
        cmd, status = hw.update(k * TS, state(pos=(1.0, -2.0, 2.5), t=k * TS), ref, TS)
        assert cmd.thrust_n == t_hi
        assert hw.limited[0]
        assert hw.sta[0].v <= v_prev
        v_prev = hw.sta[0].v
    assert status.sigma[0] < 0.0


# ---------------------------------------------------------------------------------------------
# Robust exact differentiator (H9-H11) and the translational observer (H13-H15)
# ---------------------------------------------------------------------------------------------
def _signal(t: float) -> tuple[float, float]:
    """f = 0.2 sin 3t + 0.1 t, f' = 0.6 cos 3t + 0.1 (|f''| <= 1.8 <= L = 10)."""
    return 0.2 * math.sin(3 * t) + 0.1 * t, 0.6 * math.cos(3 * t) + 0.1


@pytest.mark.parametrize("h", [0.001, 0.004, 0.02])
def test_robust_differentiator_is_exact_up_to_the_step_without_noise(h):
    """GIVEN f of known derivative sampled at 1, 4 and 20 ms (no known input) THEN after 1 s
    |z - f'| <= 2 L h (the implicit RED's accuracy, O(h)), at 20 ms too (stable for any h)."""
    d = RobustDifferentiator(10.0)
    n = int(round(4.0 / h))
    worst = 0.0
    for k in range(n + 1):
        f, fd = _signal(k * h)
        est = d.update(f, 0.0, h)
        if k * h > 1.0:
            worst = max(worst, abs(est - fd))
    assert worst <= 2 * 10.0 * h


def test_robust_differentiator_beats_the_backward_difference_on_noisy_attitude():
    """GIVEN the same signal with 1 mrad white noise (an EKF2 attitude) at 250 Hz THEN the RED's
    RMS error is below a fifth of the backward difference's (whose noise is sqrt(2) eps / h =
    0.35 rad/s), and below 0.1 rad/s."""
    rng = np.random.default_rng(5)
    d, bd = RobustDifferentiator(10.0), EulerRateDifferentiator()
    err_red, err_bd = [], []
    for k in range(2501):
        t = k * TS
        f, fd = _signal(t)
        f += 1e-3 * rng.standard_normal()
        est = d.update(f, 0.0, TS)
        back = bd.update(t, (f, 0.0, 0.0))
        if t > 1.0 and back is not None:
            err_red.append(est - fd)
            err_bd.append(back[0] - fd)
    rms_red, rms_bd = float(np.sqrt(np.mean(np.square(err_red)))), float(
        np.sqrt(np.mean(np.square(err_bd))))
    assert rms_bd == pytest.approx(math.sqrt(2) * 1e-3 / TS, rel=0.1)
    assert rms_red < 0.2 * rms_bd
    assert rms_red < 0.1


def test_robust_differentiator_recovers_the_kinematic_disturbance_from_the_known_input():
    """GIVEN phi' = u + delta with u = (W omega)_phi known (here 0.5 cos t) and delta = d4's
    2.5 sin 3t on (23), sampled at 4 ms THEN the estimate u + z follows phi' to 0.05 rad/s
    after 1 s: the mismatched d4 that W omega alone misses (errata)."""
    d = RobustDifferentiator(10.0)
    phi, worst = 0.0, 0.0
    for k in range(2001):
        t = k * TS
        u = 0.5 * math.cos(t)
        est = d.update(phi, u, TS)
        if t > 1.0:
            worst = max(worst, abs(est - (u + 2.5 * math.sin(3 * t))))
        # exact integral of phi' over the next step
        t1 = t + TS
        phi += 0.5 * (math.sin(t1) - math.sin(t)) - 2.5 / 3 * (math.cos(3 * t1) - math.cos(3 * t))
    assert worst <= 0.05


def test_translation_observer_finds_a_constant_acceleration_disturbance():
    """GIVEN exact position/velocity of a body under a known acceleration a = 0.5 and an
    unknown d = -1.2 m/s^2 THEN the observer's d converges to -1.2 and p, v to the truth."""
    obs = TranslationObserver(3.0, (10.0, 10.0, 15.0), 5.0)
    p = v = 0.0
    for _ in range(2000):
        pe, ve = obs.update((p, 0.0, 0.0), (v, 0.0, 0.0), (0.5, 0.0, 0.0), TS)
        p += TS * v + 0.5 * TS * TS * (0.5 - 1.2)
        v += TS * (0.5 - 1.2)
    obs.update((p, 0.0, 0.0), (v, 0.0, 0.0), (0.5, 0.0, 0.0), TS)
    assert obs.d[0] == pytest.approx(-1.2, abs=1e-6)
    assert obs.p is not None and obs.p[0] == pytest.approx(p, abs=1e-9)


# ---------------------------------------------------------------------------------------------
# Closed loop: reaching, continuity, disturbance rejection, control rates
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_sigma_z_reaches_zero_in_finite_time_and_stays():
    """GIVEN s1 (1 m below the helix, at rest) THEN |sigma_z| <= 0.05 first happens before
    2 sqrt|sigma(0)| / k1 (the time -k1 sig(sigma) alone takes; the integral only helps while
    sgn sigma is constant), and |sigma_z| <= 0.01, |e_z| <= 1 cm from 2 s on."""
    g = params.load_gains("sosmc_hw")
    h = run("s1", duration_s=3.0)
    t, s = h["t_s"], np.abs(h["sigma_z"])
    bound = 2.0 * math.sqrt(s[0]) / (g.k1_factor * math.sqrt(g.lipschitz.z))
    assert s[0] > 2.0  # sigma(0) = -climb - c sig(1 m): really far from the surface
    k = int(np.argmax(s <= 0.05))
    assert 0.0 < t[k] <= bound
    late = t >= 2.0
    assert np.max(s[late]) <= 0.01
    assert np.max(np.abs(h["z"] - h["z_ref"])[late]) <= 0.01


@pytest.mark.slow
def test_steady_state_thrust_is_continuous_far_below_the_papers_sosmc():
    """GIVEN s2 (d3 then smooth flight), real motors, 250 Hz THEN the thrust total variation of
    sosmc_hw is below 1 N/s and below 1e-3 of the paper's SOSMC's, which switches -beta
    sgn(sigma) every step; sosmc_hw never reaches the mixer's limits."""
    hw_m = compute_metrics(run("s2", duration_s=10.0), "s2", "sosmc_hw")
    paper = compute_metrics(run("s2", "sosmc", duration_s=10.0), "s2", "sosmc")
    assert hw_m["chattering"]["thrust"] < 1.0
    assert hw_m["chattering"]["thrust"] < 1e-3 * paper["chattering"]["thrust"]
    assert hw_m["saturated_fraction"] == 0.0


@pytest.mark.slow
def test_d3_on_w_is_rejected():
    """GIVEN s2 (1 m/s^2 on w' for 1 s, eq 19) THEN |e_z| stays below 1 cm during and after the
    pulse and the x, y, z RMSE over 20 s are below 2 mm."""
    h = run("s2", duration_s=20.0)
    assert np.max(np.abs(h["z"] - h["z_ref"])) < 0.01
    m = compute_metrics(h, "s2", "sosmc_hw")
    assert max(m["rmse"][k] for k in ("x", "y", "z")) < 0.002


@pytest.mark.slow
def test_d4_matched_and_mismatched_is_rejected():
    """GIVEN s3 (d4 = 2.5 sin 3t on (20)-(24); on (23)-(24) seen only through the attitude)
    THEN the RMSE over 20 s is below 40 mm in x, y, 10 mm in z and 10 mrad in psi (the paper's
    laws with backward-difference rates: ~35 mm x-y), with no motor saturation."""
    m = compute_metrics(run("s3", duration_s=20.0), "s3", "sosmc_hw")
    assert m["rmse"]["x"] < 0.04 and m["rmse"]["y"] < 0.04
    assert m["rmse"]["z"] < 0.01 and m["rmse"]["psi"] < 0.01
    assert m["saturated_fraction"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("decimation", [20, 1], ids=["50Hz", "1kHz"])
def test_flies_s1_at_50_hz_and_1_khz(decimation):
    """GIVEN s1 controlled at 50 Hz and at 1 kHz THEN the position error stays below the initial
    1 m and is below 1 cm over the last 2 s of 10 s (bounded and converging)."""
    h = run("s1", duration_s=10.0, decimation=decimation)
    e = np.sqrt((h["x"] - h["x_ref"]) ** 2 + (h["y"] - h["y_ref"]) ** 2
                + (h["z"] - h["z_ref"]) ** 2)
    assert np.all(np.isfinite(e))
    assert np.max(e) <= 1.01
    assert np.max(e[h["t_s"] >= 8.0]) < 0.01


# ---------------------------------------------------------------------------------------------
# Rate output (H17, H19): the kinematic disturbance the observer sees
# ---------------------------------------------------------------------------------------------
def _rates_after_a_kinematic_drift(c: HardwareSOSMC, steps: int = 500) -> tuple:
    """Roll drifting at 0.5 rad/s with a zero gyro (a delta of 0.5 rad/s in phi', the form of
    d4's mismatched part), the vehicle at the reference otherwise; the last rate command and
    the observer's delta_hat."""
    status = None
    for k in range(steps):
        phi = 0.5 * k * TS
        _, status = c.update(k * TS, state(euler=(phi, 0.0, 0.4), t=k * TS), hover_ref(), TS)
    assert status is not None
    return status.body_rate_des_flu_rad_s, c.observers[0].z


def test_rate_output_subtracts_the_observed_kinematic_disturbance(vehicle, position_loop):
    """GIVEN phi drifting at 0.5 rad/s that no gyro shows WHEN the rates are asked THEN the
    observer has delta_hat = 0.5 rad/s and the roll rate carries -delta_hat (H17): with
    integrates_rates (ArduCopter, H19) the same law without it."""
    gains = params.load_gains("sosmc_hw")
    plain = HardwareSOSMC(gains, vehicle, position_loop)
    integrating = HardwareSOSMC(gains, vehicle, position_loop)
    for c, flag in ((plain, False), (integrating, True)):
        c.follow_rate_loop((6.5, 6.5, 2.8), integrates_rates=flag)
    (p1, _, _), z1 = _rates_after_a_kinematic_drift(plain)
    (p2, _, _), z2 = _rates_after_a_kinematic_drift(integrating)
    assert z1 == pytest.approx(0.5, abs=1e-6) and z2 == pytest.approx(0.5, abs=1e-6)
    assert p1 - p2 == pytest.approx(-0.5, abs=1e-6)  # theta = 0: W^-1 keeps the roll rate


# ---------------------------------------------------------------------------------------------
# An estimate whose velocity disagrees with its position (H15b); drag as a model term (H13b)
# ---------------------------------------------------------------------------------------------
def test_translation_observer_finds_the_measured_velocitys_bias_from_the_position():
    """GIVEN a body at constant velocity 0.8 m/s, exact position, and a measured velocity
    0.3 m/s too high (an EKF's velocity against its own position) THEN with w_b = 1.5 rad/s
    the bias state converges to 0.3 and the observed velocity to the true 0.8 (the position's
    derivative); without it (w_b = 0) the observed velocity is the biased 1.1."""
    for w_b, v_expected, b_expected in ((1.5, 0.8, 0.3), (0.0, 1.1, 0.0)):
        obs = TranslationObserver(3.0, (10.0, 10.0, 15.0), 5.0, w_b)
        p = 0.0
        for _ in range(int(20.0 / TS)):
            _, ve = obs.update((p, 0.0, 0.0), (0.8 + 0.3, 0.0, 0.0), (0.0, 0.0, 0.0), TS)
            p += TS * 0.8
        assert ve[0] == pytest.approx(v_expected, abs=2e-3)
        assert obs.b[0] == pytest.approx(b_expected, abs=2e-3)


def test_position_error_dynamics_with_the_bias_state_are_critically_damped():
    """(H15b) e'' + w_p e' + w_b^2 e = 0 with w_p = 3, w_b = 1.5: a double pole at 1.5 rad/s.
    GIVEN the observer settled on a body at rest and a 0.2 m/s velocity bias switched on at
    t = 0 THEN the observed position's error never changes sign (no overshoot) and follows the
    closed form e(t) = -b t exp(-1.5 t) of that double pole (peak 0.2 / (1.5 e) = 49 mm at
    t = 1/1.5 s), within 5 % of the peak."""
    obs = TranslationObserver(3.0, (50.0, 50.0, 50.0), 5.0, 1.5)
    for _ in range(100):
        obs.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.001)
    errs, times = [], []
    for k in range(1, 6000):
        pe, _ = obs.update((0.0, 0.0, 0.0), (0.2, 0.0, 0.0), (0.0, 0.0, 0.0), 0.001)
        errs.append(pe[0])
        times.append(k * 0.001)
    e = -np.array(errs)  # measured p (0) minus observed p
    t = np.array(times)
    closed = -0.2 * t * np.exp(-1.5 * t)
    peak = 0.2 / (1.5 * math.e)
    assert np.all(e <= 1e-9)
    assert np.max(np.abs(e - closed)) < 0.05 * peak


def _fly_vehicle(scenario: str, vehicle: str, gains, conditions=None):
    from smc_offboard.conditions import IDEAL

    sc = params.load_scenario(scenario)
    return simulate(sc, "sosmc_hw", gains, params.load_vehicle(vehicle=vehicle),
                    params.load_position_loop(), actuator="motors", decimation=4,
                    euler_rates="differentiated", conditions=conditions or IDEAL).history


@pytest.mark.slow
def test_a_velocity_offset_of_the_estimate_is_not_followed():
    """GIVEN an estimate whose velocity is 5 cm/s off in x (position exact: ArduCopter SITL's
    EOF3 showed -2 cm/s) on the Viviani path THEN the law as flown (w_b = 0) holds x off by
    the closed form within 20 %: the observed position runs b / w_p ahead of the measured one
    and the loop settles at kp (e + b / w_p) = -kd b, e = -b (kd / kp + 1 / w_p) = -0.05 (6 / 9
    + 1 / 3) = -50 mm; with H15b the x RMSE is under a tenth of that."""
    from smc_offboard.conditions import Conditions
    from smc_offboard.conditions.schema import EstimateConditions

    c = Conditions("offset", estimate=EstimateConditions(vel_offset_m_s=(0.05, 0.0, 0.0)))
    g = params.load_gains("sosmc_hw")
    closed = (g.xy_kd_1_s / g.xy_kp_1_s2 + 1.0 / g.obs_pos_bw_rad_s) * 0.05
    for w_b in (0.0, g.obs_vel_bias_bw_rad_s):
        h = _fly_vehicle("viviani", "px4-sihsim-quadx",
                         dataclasses.replace(g, obs_vel_bias_bw_rad_s=w_b), c)
        late = h["t_s"] > 10.0
        ex = h["x"][late] - h["x_ref"][late]
        if w_b == 0.0:
            assert float(np.mean(ex)) == pytest.approx(-closed, rel=0.2)
        else:
            assert float(np.sqrt(np.mean(ex**2))) < 0.1 * closed


@pytest.mark.slow
def test_sih_drag_is_rejected_not_lagged_behind():
    """GIVEN PX4 SIH's airframe (linear drag 1 N s/m on 1 kg: 0.31 m/s^2 at the path's 0.31
    m/s) on the Viviani path, exact state THEN the x-y error is under a tenth of the lag that a
    position-velocity cascade without a disturbance estimate leaves, (k/m) v / (K_p K_v) with
    PX4's MPC_XY_P 0.95 and MPC_XY_VEL_P_ACC 1.8 (0.18 m at 0.31 m/s), both with the drag as
    a model term (H13b) and with the observer alone."""
    g = params.load_gains("sosmc_hw")
    lag = (1.0 / 1.0) * 0.314 / (0.95 * 1.8)
    for drag_model in (True, False):
        h = _fly_vehicle("viviani", "px4-sihsim-quadx",
                         dataclasses.replace(g, drag_model=drag_model))
        m = compute_metrics(h, "viviani", "sosmc_hw")
        assert max(m["rmse"]["x"], m["rmse"]["y"]) < 0.1 * lag, m["rmse"]
