"""Closed loop with the plant inside the test: the paper's scenarios s1-s3 (shortened)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from smc_offboard.analysis.metrics import compute_metrics, tracking_errors
from smc_offboard.control import PAPER_CONTROLLERS as CONTROLLERS
from smc_offboard.core import params
from smc_offboard.sim.loop import simulate

pytestmark = pytest.mark.slow

SHORT_S = 20.0  # s2 / s3 shortened from 40 s (one x-y loop of the curve) to keep this fast


@functools.cache
def run(scenario: str, controller: str, actuator: str = "ideal", duration_s: float | None = None,
        pulse: tuple[float, float, float] | None = None, euler_rates: str = "measured"):
    """One closed-loop run on the shipped parameters (cached: several tests read the same)."""
    sc = params.load_scenario(scenario)
    if duration_s is not None:
        sc = dataclasses.replace(sc, duration_s=duration_s)
    if pulse is not None:
        amp, start, stop = pulse
        sc = dataclasses.replace(sc, disturbances=(
            params.PulseDisturbance("pulse", amp, start, stop, (19,)),))
    return simulate(sc, controller, params.load_gains(controller), params.load_vehicle(),
                    params.load_position_loop(), actuator=actuator,
                    euler_rates=euler_rates).history


@pytest.mark.parametrize("name", ["sosmc", "fosmc"])
def test_reaching_sigma_z_before_the_eq33_bound_in_ideal_mode(name):
    """GIVEN s1 (vehicle 1 m below the helix, at rest; ideal actuator) WHEN the loop runs
    THEN |sigma_z| <= 0.05 before t_f = sqrt(2) |sigma(0)| / alpha with alpha = sqrt(2) beta_z,
    i.e. |sigma(0)| / beta_z (eq 33, erratum 8), plus 3 Ts, and stays in the 2 beta Ts band."""
    sc = params.load_scenario("s1")
    g = params.load_gains(name)
    h = run("s1", name, "ideal", 1.0)
    # sigma(0) from the initial condition: e = -1 m, e' = 0 - climb rate
    e0 = sc.initial.pos_offset_enu_m[2]
    ed0 = -sc.trajectory.climb_m_s
    if name == "sosmc":
        sigma0 = ed0 + g.c.z * e0 * (e0 * e0 + g.reg_length_m**2) ** -0.25
    else:
        sigma0 = ed0 + g.lam.z * e0
    assert h["sigma_z"][0] == pytest.approx(sigma0, rel=1e-9)
    beta = g.beta.z
    alpha = math.sqrt(2.0) * beta
    t_f = math.sqrt(2.0) * abs(sigma0) / alpha
    assert t_f == pytest.approx(abs(sigma0) / beta)
    t = h["t_s"]
    reached = np.abs(h["sigma_z"]) <= 0.05
    assert reached.any()
    k = int(np.argmax(reached))
    assert t[k] <= t_f + 3 * sc.ts_s
    assert t[k] > 0.5 * t_f  # not trivially: sigma really travels at ~beta
    assert np.max(np.abs(h["sigma_z"][k:])) <= 2 * beta * sc.ts_s


def test_s1_sosmc_settles_altitude_before_fosmc():
    """GIVEN s1 (paper Fig. 4) THEN z settles (|e_z| < 1 cm for good) with SOSMC, and FOSMC with
    the same beta takes longer."""
    m = {c: compute_metrics(run("s1", c), "s1", c) for c in ("sosmc", "fosmc")}
    t_sosmc, t_fosmc = m["sosmc"]["settle_s"]["z"], m["fosmc"]["settle_s"]["z"]
    assert t_sosmc is not None
    assert t_fosmc is None or t_fosmc > t_sosmc


def _all_finite(h) -> bool:
    return all(np.all(np.isfinite(col)) for col in h.values())


def _assert_bounded(h) -> None:
    """The generous limits: x, y 0.5 m; z 5 cm; psi 0.3 rad; tilt 0.5 rad; nothing NaN."""
    assert _all_finite(h)
    e = tracking_errors(h)
    assert np.max(np.abs(e["x"])) < 0.5 and np.max(np.abs(e["y"])) < 0.5
    assert np.max(np.abs(e["z"])) < 0.05
    assert np.max(np.abs(e["psi"])) < 0.3
    assert np.max(np.abs(h["phi"])) < 0.5 and np.max(np.abs(h["theta"])) < 0.5


@pytest.mark.parametrize("actuator", ["ideal", "motors"])
@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("scenario", ["s2", "s3"])
def test_s2_s3_stay_bounded_for_every_controller_and_actuator(scenario, controller, actuator):
    """GIVEN s2 (d3 pulse on (19)) or s3 (d4 = 2.5 sin 3t on (20)-(24)), 20 s WHEN flown by
    each controller with ideal or saturating motors THEN no NaN, and the errors stay within
    generous limits (x, y 0.5 m; z 5 cm; psi 0.3 rad; tilt 0.5 rad)."""
    h = run(scenario, controller, actuator, SHORT_S)
    _assert_bounded(h)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_s3_stays_bounded_with_euler_rates_differentiated_from_the_attitude(controller):
    """GIVEN s3 with the controller fed a backward difference of the attitude (what the offboard
    side can do with MAVLink telemetry) THEN the same generous limits hold as with the measured
    Euler rates."""
    h = run("s3", controller, "ideal", SHORT_S, euler_rates="differentiated")
    _assert_bounded(h)


def test_s3_hga_cuts_thrust_chattering():
    """GIVEN s3 (paper Fig. 12) THEN SOSMC-HGA's thrust chattering (total variation / s) is
    below SOSMC's."""
    ch = {c: compute_metrics(run("s3", c, "ideal", SHORT_S), "s3", c)["chattering"]["thrust"]
          for c in ("sosmc", "sosmc_hga")}
    assert ch["sosmc_hga"] < 0.5 * ch["sosmc"]


def test_sosmc_rejects_the_paper_d3_pulse():
    """GIVEN s2's d3(t) = s(t) - s(t - 1) (1 m/s^2 on (19)) THEN with SOSMC |e_z| < 1 cm from
    1 s after the pulse ends (and, with beta_z = 100 >> 1, all along)."""
    h = run("s2", "sosmc", "ideal", SHORT_S)
    e = tracking_errors(h)["z"]
    t = h["t_s"]
    assert np.max(np.abs(e[t >= 2.0])) < 0.01
    assert np.max(np.abs(e)) < 0.01


@pytest.mark.parametrize("actuator", ["ideal", "motors"])
@pytest.mark.parametrize("amplitude", [5.0, -15.0])
def test_sosmc_rejects_a_stronger_matched_pulse_within_motor_authority(actuator, amplitude):
    """GIVEN a d3-like pulse of 5 m/s^2 (up) or -15 m/s^2 (down) on (19) for 2 <= t < 3 s,
    within what the motors can oppose (0 <= T <= 49 N) WHEN flown by SOSMC THEN the z error stays
    below 1 cm during the pulse and from 1 s after it ends."""
    h = run("s2", "sosmc", actuator, 5.0, (amplitude, 2.0, 3.0))
    e = tracking_errors(h)["z"]
    t = h["t_s"]
    assert np.max(np.abs(e[(t >= 2.0) & (t < 3.0)])) < 0.01
    assert np.max(np.abs(e[t >= 4.0])) < 0.01


def test_s1_history_columns_are_consistent_with_the_laws_and_the_helix():
    """GIVEN the s1 SOSMC history THEN the reference columns are the helix (cos 0.5t, sin 0.5t,
    2 + 0.1t), e_z = z - z_ref, sigma_z = e_z' + c_z sig(e_z), and the recorded thrust is
    m (g + z''_ref + u_eq + u_sw) / (c_phi c_theta) (eq 37 in its exact form)."""
    h = run("s1", "sosmc")
    g = params.load_gains("sosmc")
    v = params.load_vehicle()
    t = h["t_s"]
    assert_allclose = np.testing.assert_allclose
    assert_allclose(t[1] - t[0], 1e-3)
    assert_allclose(h["x_ref"], np.cos(0.5 * t), atol=1e-12)
    assert_allclose(h["y_ref"], np.sin(0.5 * t), atol=1e-12)
    assert_allclose(h["z_ref"], 2.0 + 0.1 * t, atol=1e-12)
    assert_allclose(h["e_z"], h["z"] - h["z_ref"], atol=1e-12)
    assert_allclose(h["edot_z"], h["vz"] - 0.1, atol=1e-12)
    e = h["e_z"]
    assert_allclose(h["sigma_z"], h["edot_z"] + g.c.z * e * (e * e + g.reg_length_m**2) ** -0.25,
                    atol=1e-9)
    thrust = v.mass_kg * (v.gravity_m_s2 + h["ueq_z"] + h["usw_z"]) / (
        np.cos(h["phi"]) * np.cos(h["theta"]))
    assert_allclose(h["thrust_n"], thrust, rtol=1e-9)
    assert set(np.unique(h["usw_z"])) <= {-g.beta.z, 0.0, g.beta.z}
