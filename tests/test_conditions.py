"""Realistic conditions: the loader, each model against its closed form, and the simulator's
contract (ideal = the paper's world bit for bit; seeded; metrics on the true state)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from smc_offboard.conditions import (
    IDEAL,
    Conditions,
    DelayLine,
    DrydenGusts,
    EstimateModel,
    World,
    dryden_low_altitude,
    known_conditions,
    load_conditions,
    real_vehicle,
)
from smc_offboard.conditions.schema import (
    EstimateConditions,
    LinkConditions,
    MismatchConditions,
    TurbulenceConditions,
    WindConditions,
)
from smc_offboard.core import params
from smc_offboard.core.types import VehicleState
from smc_offboard.model.dynamics import PlantInput
from smc_offboard.sim.loop import simulate

SHIPPED = ("ideal", "px4-ekf", "windy", "field")


def _write(tmp_path, name: str, text: str):
    d = tmp_path / "conditions"
    d.mkdir(exist_ok=True)
    (d / f"{name}.yaml").write_text(text)
    return tmp_path


# ------------------------------------------------------------------------------- loader
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_conditions_load(name):
    c = load_conditions(name)
    assert c.name == name
    assert c.ideal == (name == "ideal")


def test_the_shipped_set_is_the_issue_s_four_at_least():
    assert set(SHIPPED) <= set(known_conditions())


def test_base_is_read_first_and_overridden_key_by_key():
    """GIVEN windy (base px4-ekf) and field (base windy) THEN each inherits what it does not
    set and replaces what it does."""
    ekf, windy, field = (load_conditions(n) for n in ("px4-ekf", "windy", "field"))
    assert windy.estimate == ekf.estimate and windy.link == ekf.link
    assert windy.wind.mean_enu_m_s == (5.0, 0.0, 0.0)
    assert field.wind == windy.wind
    assert field.link.loss_fraction == 0.02
    assert field.link.telemetry_latency_s == ekf.link.telemetry_latency_s
    assert field.mismatch.mass_fraction == 0.15
    assert field.motors.time_constant_s == 0.03


@pytest.mark.parametrize("text, key", [
    ("estimate: {pos_sigma_m: [0.1, -0.1, 0.1]}\n", "estimate.pos_sigma_m[1]: must be >= 0"),
    ("link: {telemetry_latency_s: -0.001}\n", "link.telemetry_latency_s: must be >= 0"),
    ("mismatch: {mass_fraction: -1.0}\n", "mismatch.mass_fraction: must be >= -0.9"),
    ("link: {loss: 0.1}\n", "link.loss: unknown key"),
    ("base: nowhere\n", "base: unknown conditions 'nowhere'"),
    ("base: bad\n", "base: 'bad' includes itself"),
])
def test_bad_condition_files_name_the_file_and_the_key(tmp_path, text, key):
    d = _write(tmp_path, "bad", text)
    with pytest.raises(params.ParamError) as err:
        load_conditions("bad", d)
    assert "bad.yaml" in str(err.value) and key in str(err.value)


def test_an_unknown_condition_name_lists_the_known_ones():
    with pytest.raises(params.ParamError, match="unknown conditions 'stormy'.*px4-ekf"):
        load_conditions("stormy")


def test_a_mismatch_that_makes_the_plant_impossible_is_refused(vehicle):
    c = Conditions("x", motors=dataclasses.replace(IDEAL.motors, thrust_coeff_error=-0.5))
    assert real_vehicle(vehicle, c).thrust_coeff_n_s2 == pytest.approx(
        0.5 * vehicle.thrust_coeff_n_s2)
    impossible = Conditions("x", mismatch=MismatchConditions(inertia_fraction=(0, -1.0, 0)))
    with pytest.raises(params.ParamError, match="iyy_kg_m2"):
        real_vehicle(vehicle, impossible)


def test_real_vehicle_applies_each_mismatch(vehicle):
    v = real_vehicle(vehicle, load_conditions("field"))
    assert v.mass_kg == pytest.approx(1.15 * vehicle.mass_kg)
    assert v.ixx_kg_m2 == pytest.approx(1.2 * vehicle.ixx_kg_m2)
    assert v.izz_kg_m2 == pytest.approx(1.2 * vehicle.izz_kg_m2)
    assert v.motor_time_constant_s == 0.03
    assert v.thrust_coeff_n_s2 == pytest.approx(0.97 * vehicle.thrust_coeff_n_s2)
    assert real_vehicle(vehicle, IDEAL) == vehicle


# ------------------------------------------------------------------------------ estimate
def _truth(t: float, x: float = 0.0) -> VehicleState:
    return VehicleState(t, (x, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_estimate_noise_has_the_configured_sigma_per_axis():
    cfg = EstimateConditions(pos_sigma_m=(0.02, 0.05, 0.1), rate_sigma_rad_s=(0.0, 0.0, 0.3))
    est = EstimateModel(cfg, np.random.default_rng(7))
    est.push(_truth(0.0))
    samples = np.array([(*s.pos_enu_m, *s.rates_flu_rad_s)
                        for s in (est.estimate(0.0) for _ in range(20000))])
    sd = samples.std(axis=0)
    np.testing.assert_allclose(sd[:3], (0.02, 0.05, 0.1), rtol=0.03)
    np.testing.assert_allclose(sd[3:5], 0.0, atol=1e-15)
    assert sd[5] == pytest.approx(0.3, rel=0.03)
    np.testing.assert_allclose(samples[:, 2].mean(), 1.0, atol=3 * 0.1 / math.sqrt(20000))


def test_bias_random_walk_std_grows_as_sqrt_t():
    """GIVEN a bias walk of 0.01 m/sqrt(s) and no white noise WHEN 500 independent estimators
    are read every 10 ms for 4 s THEN the bias std is 0.01 sqrt(4) = 0.02 m (+-10 %)."""
    cfg = EstimateConditions(pos_bias_walk_m_sqrt_s=(0.01, 0.0, 0.0))
    finals = []
    for seed in range(500):
        est = EstimateModel(cfg, np.random.default_rng(seed))
        est.push(_truth(0.0))
        for k in range(401):
            s = est.estimate(k * 0.01)
        finals.append(s.pos_enu_m[0])
    assert np.std(finals) == pytest.approx(0.02, rel=0.1)


def test_estimate_lag_returns_the_truth_of_lag_ago():
    est = EstimateModel(EstimateConditions(lag_s=0.004), np.random.default_rng(0))
    for k in range(20):
        est.push(_truth(k * 0.001, x=float(k)))
    s = est.estimate(0.019)
    assert s.t_s == 0.019 and s.pos_enu_m[0] == 15.0  # truth at 0.015 s


# ---------------------------------------------------------------------------------- link
def test_delay_line_latency_and_jitter_bounds():
    line: DelayLine[int] = DelayLine(0.005, 0.004, 0.0, np.random.default_rng(1))
    arrivals = []
    for k in range(2000):
        line.send(k * 0.1, k)
        t = k * 0.1
        got = None
        while got is None:
            t += 0.0001
            got = line.receive(t)
        assert got == k
        arrivals.append(t - k * 0.1)
    assert 0.005 <= min(arrivals) and max(arrivals) <= 0.009 + 2e-4
    assert np.mean(arrivals) == pytest.approx(0.007, abs=3e-4)


def test_delay_line_loss_fraction():
    line: DelayLine[int] = DelayLine(0.0, 0.0, 0.1, np.random.default_rng(2))
    got = 0
    for k in range(20000):
        line.send(float(k), k)
        got += line.receive(float(k)) is not None
    assert line.lost == 20000 - got
    assert line.lost / 20000 == pytest.approx(0.1, abs=3 * math.sqrt(0.09 / 20000))


def test_delay_line_never_hands_out_an_older_message_than_the_last():
    line: DelayLine[int] = DelayLine(0.0, 0.05, 0.0, np.random.default_rng(3))
    last = -1
    for k in range(3000):
        line.send(k * 0.001, k)
        m = line.receive(k * 0.001)
        if m is not None:
            assert m > last
            last = m


def test_an_instant_link_delivers_in_the_same_step():
    line: DelayLine[str] = DelayLine.telemetry(LinkConditions(), np.random.default_rng(0))
    line.send(1.0, "a")
    assert line.receive(1.0) == "a" and line.receive(1.0) is None


# ---------------------------------------------------------------------------------- wind
def test_dryden_low_altitude_closed_form():
    """MIL-F-8785C below 1000 ft: L_w = h, sigma_w = 0.1 W20; at h = 20 ft
    sigma_u / sigma_w = 1 / (0.177 + 0.000823 * 20)^0.4 and L_u = 20 / (...)^1.2 ft."""
    (su, sv, sw), (lu, lv, lw) = dryden_low_altitude(20 * 0.3048, 15.0)
    den = 0.177 + 0.000823 * 20
    assert sw == pytest.approx(1.5)
    assert su == sv == pytest.approx(1.5 / den**0.4)
    assert lw == pytest.approx(20 * 0.3048)
    assert lu == lv == pytest.approx(20 / den**1.2 * 0.3048)


def test_dryden_gusts_have_the_model_s_variance_and_correlation_time():
    cfg = TurbulenceConditions("dryden", 15.4, 2.5)
    g = DrydenGusts(cfg, 5.0, 0.01, np.random.default_rng(11))
    out = np.array([g.step() for _ in range(200_000)])  # 2000 s
    sd = out.std(axis=0)
    np.testing.assert_allclose(sd, (g.s_u, g.s_v, g.s_w), rtol=0.12)
    lag = int(round(g.tau[0] / 0.01))
    u = out[:, 0] - out[:, 0].mean()
    rho = float(np.mean(u[:-lag] * u[lag:]) / np.var(u))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.1)


def test_steady_wind_pushes_a_hovering_vehicle_downwind_through_rotor_drag(vehicle):
    """GIVEN 5 m/s towards the east, k = 0.15 1/s, a level vehicle at rest facing east (yaw 0)
    THEN the body x specific force is +k * 5 = 0.75 m/s^2 and nothing else is added; facing
    north (yaw pi/2) the wind is on body -y (right): y force -0.75."""
    c = Conditions("w", wind=WindConditions((5.0, 0.0, 0.0), rotor_drag_1_s=0.15))
    w = World(c, vehicle, 0.001)
    u = PlantInput(12.0, 0.0, 0.0, 0.0)
    w.begin_step(0.0, (0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0), u)
    assert w.extra is not None
    np.testing.assert_allclose(w.extra, [0, 0, 0, 0.75, 0, 0, 0, 0, 0, 0, 0, 0], atol=1e-12)
    w.begin_step(0.0, (0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, math.pi / 2), u)
    np.testing.assert_allclose(w.extra[3:5], (0.0, -0.75), atol=1e-12)


def test_centre_of_gravity_forward_pitches_the_nose_down(vehicle):
    """Thrust acting 1 cm behind the CoG: tau_y = +r_x T (FLU: +y rotation is nose down)."""
    c = Conditions("c", mismatch=MismatchConditions(cog_offset_flu_m=(0.01, 0.0, 0.0)))
    w = World(c, vehicle, 0.001)
    w.begin_step(0.0, (0.0,) * 12, PlantInput(12.0, 0.0, 0.0, 0.0))
    assert w.extra is not None
    assert w.extra[7] == pytest.approx(0.01 * 12.0 / vehicle.iyy_kg_m2)
    assert w.extra[6] == 0.0


def test_battery_sag_scales_what_the_rotors_give(vehicle):
    c = load_conditions("field")
    w = World(c, vehicle, 0.001)
    u = w.begin_step(60.0, (0.0,) * 12, PlantInput(10.0, 0.1, 0.2, 0.3))
    assert u.thrust_n == pytest.approx(10.0 * 0.98)
    assert u.torque_z_nm == pytest.approx(0.3 * 0.98)


# ----------------------------------------------------------------------------- simulator
def _run(controller="sosmc_hga", conditions=IDEAL, seed=None, scenario="s2", duration=2.0):
    sc = dataclasses.replace(params.load_scenario(scenario), duration_s=duration)
    return simulate(sc, controller, params.load_gains(controller), params.load_vehicle(),
                    params.load_position_loop(), "motors", 4, euler_rates="differentiated",
                    conditions=conditions, seed=seed)


def test_ideal_conditions_are_the_paper_s_world_bit_for_bit():
    a, b = _run(), _run(conditions=load_conditions("ideal"))
    for k in a.history:
        np.testing.assert_array_equal(a.history[k], b.history[k])


def test_a_run_is_reproducible_from_its_seed_and_changes_with_it():
    c = load_conditions("field")
    a, b, other = _run(conditions=c), _run(conditions=c), _run(conditions=c, seed=99)
    np.testing.assert_array_equal(a.history["z"], b.history["z"])
    assert not np.array_equal(a.history["z"], other.history["z"])
    assert other.seed == 99 and a.seed == c.seed


def test_metrics_are_on_the_true_state_not_on_the_noisy_estimate():
    """GIVEN 0.2 m of position noise in the estimate THEN the recorded position is the plant's:
    its step-to-step change is far below the noise (a smooth trajectory)."""
    noisy = Conditions("n", estimate=EstimateConditions(pos_sigma_m=(0.2, 0.2, 0.2)))
    h = _run(conditions=noisy).history
    assert np.max(np.abs(np.diff(h["x"]))) < 0.01


def test_latency_reaches_the_closed_loop():
    late = Conditions("l", link=LinkConditions(telemetry_latency_s=0.02))
    a, b = _run().history, _run(conditions=late).history
    assert not np.allclose(a["thrust_n"], b["thrust_n"])


def _x_bias_runs(order: int, dt: float, steps: int) -> tuple[np.ndarray, ...]:
    """Across 400 estimators of walk 0.01 m/sqrt(s), tau 2 s on x, estimated every ``dt``: the
    x error at t = 0, at ``steps * dt`` and its change over the last step."""
    cfg = EstimateConditions(pos_bias_walk_m_sqrt_s=(0.01, 0.0, 0.0), bias_time_constant_s=2.0,
                             bias_order=order)
    out = np.zeros((400, 3))
    for seed in range(400):
        est = EstimateModel(cfg, np.random.default_rng(seed))
        est.push(_truth(0.0))
        xs = [est.estimate(k * dt).pos_enu_m[0] for k in range(steps + 1)]
        out[seed] = (xs[0], xs[-1], xs[-1] - xs[-2])
    return out[:, 0], out[:, 1], out[:, 2]


def test_a_gauss_markov_bias_is_stationary_at_walk_sqrt_tau_over_2():
    """GIVEN walk 0.01 m/sqrt(s) and tau 2 s THEN across 400 estimators the bias std is
    0.01 sqrt(1) = 0.01 m at the start and still after 10 s (it does not grow)."""
    start, end, _ = _x_bias_runs(1, 0.1, 100)
    assert np.std(start) == pytest.approx(0.01, rel=0.12)
    assert np.std(end) == pytest.approx(0.01, rel=0.12)


def test_the_history_holds_the_applied_thrust_inside_the_actuator_band(vehicle):
    """The controls figure draws what the rotors gave beside what was asked: the paper's
    SOSMC asks far outside 0..T_max, the rotors give inside it."""
    res = _run("sosmc", scenario="s1", duration=1.0)
    h = res.history
    assert res.thrust_max_n == pytest.approx(vehicle.max_thrust_n)
    assert h["thrust_n"].min() < 0.0 or h["thrust_n"].max() > vehicle.max_thrust_n
    assert 0.0 <= h["thrust_applied_n"].min()
    assert h["thrust_applied_n"].max() <= vehicle.max_thrust_n * (1 + 1e-9)


def test_a_velocity_bias_walk_biases_the_velocity_only():
    cfg = EstimateConditions(vel_bias_walk_m_s_sqrt_s=(0.0, 0.02, 0.0), bias_time_constant_s=2.0)
    vy, px = [], []
    for seed in range(300):
        est = EstimateModel(cfg, np.random.default_rng(seed))
        est.push(_truth(0.0))
        s = est.estimate(0.0)
        vy.append(s.vel_enu_m_s[1])
        px.append(s.pos_enu_m[0])
    assert np.std(vy) == pytest.approx(0.02, rel=0.15)
    assert np.std(px) == 0.0


def test_a_second_order_bias_keeps_the_std_and_is_smooth():
    """GIVEN walk 0.01 m/sqrt(s), tau 2 s, bias_order 2 THEN across 400 estimators the bias std
    is the first-order one's, 0.01 m, at the start and after 10 s; and its change over 0.01 s
    has a std of about std * 0.01 / tau / sqrt 2 ~ 0.035 mm (a first-order walk's is walk
    sqrt(0.01) = 1 mm): under a tenth of the first-order walk's."""
    start, end, step = _x_bias_runs(2, 0.01, 1000)
    assert np.std(start) == pytest.approx(0.01, rel=0.12)
    assert np.std(end) == pytest.approx(0.01, rel=0.12)
    _, _, step1 = _x_bias_runs(1, 0.01, 1000)
    assert np.std(step1) == pytest.approx(0.001, rel=0.12)
    assert np.std(step) < 0.1 * np.std(step1)
