"""The batch engine against the scalar simulator, sample by sample (issue 12 item 2).

The reference is ``run_scalar`` (``sim.simulate`` plus the outcome of its history); the engine
must give the same RMSE, max error, boundedness and step count to 1e-9 for one sample and for
a mixed batch, the same plant state at every row, and a diverging sample must not touch the
others. Scenario durations are cut to fractions of a second so that this file takes seconds.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest

from smc_offboard.analysis.metrics import compute_metrics
from smc_offboard.batch import (
    BOUND_M,
    SimSetup,
    arrays,
    batchable,
    hardware_law,
    run_batch,
    run_scalar,
)
from smc_offboard.batch.group import Group
from smc_offboard.batch.hardware_class import HardwareClass
from smc_offboard.batch.seen import Seen
from smc_offboard.batch.setup import outcome_of_history
from smc_offboard.batch.trig import Trig
from smc_offboard.conditions import IDEAL, load_conditions
from smc_offboard.control import super_twisting
from smc_offboard.control.observers import RobustDifferentiator, TranslationObserver
from smc_offboard.control.saturation import limit_command
from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.core import frames, params
from smc_offboard.core.params import SineDisturbance
from smc_offboard.model import allocation
from smc_offboard.model.dynamics import to_vehicle_state
from smc_offboard.model.mixer import mix
from smc_offboard.sim.loop import SimulationDiverged, simulate
from smc_offboard.sim.trajectories import make_trajectory

VEHICLE = params.load_vehicle()
LOOP = params.load_position_loop()
TOL = 1e-9


def setup(scenario: str = "s3", controller: str = "sosmc", duration: float = 0.3,
          **kw: object) -> SimSetup:
    sc = dc.replace(params.load_scenario(scenario), duration_s=duration)
    return SimSetup(sc, controller, kw.pop("gains", params.load_gains(controller)),
                    kw.pop("vehicle", VEHICLE), LOOP, **kw)  # type: ignore[arg-type]


def assert_same(a: object, b: object) -> None:
    """Outcomes equal to TOL (relative, or absolute near zero)."""
    assert a.bounded == b.bounded and a.steps == b.steps  # type: ignore[attr-defined]
    for field in ("rmse", "max_abs"):
        x, y = getattr(a, field), getattr(b, field)
        assert x.keys() == y.keys() == {"x", "y", "z", "phi", "theta", "psi"}
        for k in x:
            if math.isinf(y[k]):
                assert math.isinf(x[k]), (field, k)
            else:
                assert x[k] == pytest.approx(y[k], rel=TOL, abs=TOL * 1e-3), (field, k)


def mixed() -> list[SimSetup]:
    """Different vehicles, inertias, disturbances, rates, controllers and actuators."""
    s3 = params.load_scenario("s3")
    out = []
    for i, (ctrl, act, dec, rates) in enumerate([
            ("sosmc", "motors", 1, "measured"), ("fosmc", "motors", 2, "measured"),
            ("sosmc_hga", "motors", 1, "measured"), ("sosmc", "ideal", 5, "rebuilt"),
            ("sosmc_hga", "ideal", 4, "differentiated"), ("fosmc", "ideal", 1, "measured"),
            ("px4_cascade", "motors", 2, "measured"), ("px4_cascade", "ideal", 1, "measured")]):
        f = 0.8 + 0.05 * i
        vehicle = dc.replace(VEHICLE, mass_kg=VEHICLE.mass_kg * f, ixx_kg_m2=0.0128 * (2 - f),
                             arm_length_m=0.2 + 0.002 * i,
                             motor_time_constant_s=0.02 if i % 3 == 0 else 0.0)
        dist = SineDisturbance("sine", 2.5 * (0.5 + 0.12 * i), 3.0 + 0.3 * i,
                               (20, 21, 22, 23, 24), 0.1 * i)
        sc = dc.replace(s3, duration_s=0.3, disturbances=(dist,),
                        initial=dc.replace(s3.initial, pos_offset_enu_m=(0.01 * i, 0.0, -0.02)))
        cond = IDEAL if i % 2 else dc.replace(
            IDEAL, name="mismatch", mismatch=dc.replace(IDEAL.mismatch, mass_fraction=0.1 * f,
                                                        inertia_fraction=(0.1, -0.1, 0.05)))
        out.append(SimSetup(sc, ctrl, params.load_gains(ctrl), vehicle, LOOP, act, dec, rates,
                            cond))
    out.append(setup("s1", "sosmc", 0.3, actuator="motors"))
    out.append(setup("s2", "sosmc_hga", 1.2, actuator="motors"))  # the d3 pulse starts at 1 s
    out += [dc.replace(out[i], controller="sosmc_hw", gains=params.load_gains("sosmc_hw"))
            for i in (0, 3)]
    return out


@pytest.mark.parametrize("s", [setup("s1", "sosmc", actuator="motors"),
                               setup("s2", "fosmc", 1.1, actuator="ideal", decimation=4),
                               setup("s3", "sosmc_hga", actuator="motors",
                                     euler_rates="differentiated"),
                               setup("s1", "px4_cascade", actuator="motors", decimation=2)],
                         ids=["s1-sosmc-motors", "s2-fosmc-ideal-250Hz", "s3-hga-diff",
                              "s1-px4-500Hz"])
def test_one_sample_equals_the_scalar_simulator(s: SimSetup) -> None:
    assert batchable(s)
    [b] = run_batch([s])
    assert_same(b, run_scalar(s))
    assert b.bounded and b.steps == s.steps


def test_mixed_batch_equals_each_sample_alone() -> None:
    setups = mixed()
    assert all(batchable(s) for s in setups)
    batch = run_batch(setups)
    assert len(batch) == len(setups)
    rmse_z = {b.rmse["z"] for b in batch}
    assert len(rmse_z) == len(batch)  # the samples really differ
    for s, b in zip(setups, batch, strict=True):
        assert_same(b, run_scalar(s))
    assert run_batch(setups, threads=2) == batch  # chunks on threads: the same numbers


def test_plant_state_equals_the_history_at_every_row() -> None:
    kinds = [("sosmc_hga", "motors", 1, "measured"), ("fosmc", "ideal", 2, "rebuilt"),
             ("sosmc", "motors", 5, "differentiated"), ("px4_cascade", "motors", 1, "measured")]
    setups = [dc.replace(s, controller=c, gains=params.load_gains(c), actuator=a, decimation=d,
                         euler_rates=r) for s, (c, a, d, r) in zip(mixed(), kinds, strict=False)]
    rows: list[np.ndarray] = []
    Group(setups).run(lambda k, x: rows.append(np.array(x)))
    states = np.stack(rows)  # (rows, 12, N)
    cols = ("x", "y", "z", None, None, None, "p", "q", "r", "phi", "theta", "psi")
    for j, s in enumerate(setups):
        h = simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop, s.actuator,
                     s.decimation, euler_rates=s.euler_rates, conditions=s.conditions).history
        assert states.shape[0] == len(h["t_s"])
        for i, c in enumerate(cols):
            if c is not None:
                np.testing.assert_allclose(states[:, i, j], h[c], rtol=1e-12, atol=1e-15)


def test_control_rates_mixed_inside_one_control_class() -> None:
    """Samples of one controller, actuator and Euler-rate source at different rates share a
    control class (each controlled at its own rate, the motors' lag on every step): every
    row's state is each one's history, and the outcomes are run_scalar's."""
    base = mixed()[:6]
    kinds = [("sosmc_hga", "motors", d, "measured") for d in (1, 2, 5, 8)] + [
        ("sosmc", "ideal", d, "differentiated") for d in (1, 4, 10)] + [
        ("fosmc", "motors", d, "rebuilt") for d in (3, 2)]
    setups = [dc.replace(base[i % len(base)], controller=c, gains=params.load_gains(c),
                         actuator=a, decimation=d, euler_rates=r)
              for i, (c, a, d, r) in enumerate(kinds)]
    assert any(s.vehicle.motor_time_constant_s > 0.0 for s in setups if s.actuator == "motors")
    group = Group(setups)
    assert len(group.loops) == 3
    rows: list[np.ndarray] = []
    outcomes = group.run(lambda k, x: rows.append(np.array(x)))
    states = np.stack(rows)
    for j, s in enumerate(setups):
        h = simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop, s.actuator,
                     s.decimation, euler_rates=s.euler_rates, conditions=s.conditions).history
        for i, c in enumerate(("x", "y", "z", None, None, None, "p", "q", "r", "phi", "theta",
                               "psi")):
            if c is not None:
                np.testing.assert_array_equal(states[:, i, j], h[c])
        assert_same(outcomes[j], run_scalar(s))
    # alone, or among other samples: the same numbers
    assert run_batch(setups[::-1]) == outcomes[::-1]


def test_scalar_outcome_is_the_metrics_rmse() -> None:
    s = setup("s3", "sosmc", 0.5)
    o = run_scalar(s)
    h = simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop,
                 s.actuator).history
    m = compute_metrics(h, "s3", "sosmc")
    for k in ("x", "y", "z", "psi"):
        assert o.rmse[k] == pytest.approx(m["rmse"][k], rel=1e-12)
    assert o.max_abs["phi"] == pytest.approx(float(np.max(np.abs(h["phi"] - h["phi_ref"]))))


def test_a_diverging_sample_is_unbounded_and_leaves_the_others_alone() -> None:
    g = params.load_gains("fosmc")
    absurd = dc.replace(g, lam=dc.replace(g.lam, phi=1e4, theta=1e4))
    good = [setup("s2", "fosmc", 0.5, actuator="ideal"), setup("s2", "fosmc", 0.5,
                                                                actuator="ideal", decimation=1)]
    bad = setup("s2", "fosmc", 0.5, actuator="ideal", gains=absurd)
    out = run_batch([good[0], bad, good[1]])
    ref_bad = run_scalar(bad)
    assert not ref_bad.bounded and 0 < ref_bad.steps < bad.steps
    assert_same(out[1], ref_bad)
    assert all(math.isinf(v) for v in out[1].rmse.values())
    for s, o in zip(good, (out[0], out[2]), strict=True):
        assert o.bounded and all(math.isfinite(v) for v in o.rmse.values())
        assert_same(o, run_scalar(s))


def test_ended_samples_leave_a_group_of_control_classes_alone() -> None:
    """A quarter of the group ended (an eighth suffices): the group drops it (every class
    keeps its live samples' state, the disturbances their amplitudes) and flies on; the others
    stay the scalar simulator's."""
    g = params.load_gains("fosmc")
    lagged = dc.replace(VEHICLE, motor_time_constant_s=0.02)

    def scaled(s: SimSetup, f: float) -> SimSetup:  # d4's amplitude x f
        return dc.replace(s, scenario=dc.replace(s.scenario, disturbances=tuple(
            dc.replace(d, amplitude=d.amplitude * f) for d in s.scenario.disturbances)))

    bad = setup("s3", "fosmc", 0.5, actuator="ideal",
                gains=dc.replace(g, lam=dc.replace(g.lam, phi=1e4, theta=1e4)))
    setups = [scaled(setup("s3", "sosmc", 0.5, actuator="motors", decimation=2,
                           vehicle=lagged), 0.6), bad,
              scaled(setup("s3", "fosmc", 0.5, actuator="motors", vehicle=lagged), 1.4),
              scaled(setup("s3", "sosmc_hga", 0.5, actuator="ideal", decimation=4), 0.8)]
    out = run_batch(setups)
    assert not out[1].bounded and 0 < out[1].steps < bad.steps
    assert all(o.bounded for o in (out[0], out[2], out[3]))
    for s, o in zip(setups, out, strict=True):
        assert_same(o, run_scalar(s))  # the scalar one ends on sin(inf) of an RK4 stage


def test_leaving_the_bound_stops_the_sample_there() -> None:
    far = setup("s1", "sosmc", 0.3, actuator="ideal")
    sc = dc.replace(far.scenario, initial=dc.replace(far.scenario.initial,
                                                    pos_offset_enu_m=(0.0, 0.0, -BOUND_M - 1)))
    s = dc.replace(far, scenario=sc)
    [o] = run_batch([s])
    assert not o.bounded and o.steps == 0
    assert_same(o, run_scalar(s))


def test_what_is_not_batchable_runs_through_the_scalar_simulator() -> None:
    assert batchable(setup("s2", "sosmc_hw", 0.2))
    hw = setup("s2", "sosmc_hga", 0.2, gains=params.load_gains("sosmc"),
               conditions=load_conditions("px4-ekf"))
    windy = setup("s2", "sosmc", 0.2, conditions=load_conditions("windy"))
    field = setup("s2", "sosmc_hw", 0.2, conditions=load_conditions("field"))
    assert not batchable(hw) and batchable(windy)
    assert not batchable(setup("s2", "sosmc_hw", 0.2, gains=params.load_gains("sosmc")))
    assert not batchable(setup("s2", "sosmc_hga", 0.2, gains=params.load_gains("sosmc")))
    assert batchable(setup("s2", "sosmc", 0.2, conditions=dc.replace(
        IDEAL, motors=dc.replace(IDEAL.motors, time_constant_s=0.03, thrust_coeff_error=0.1))))
    assert batchable(field)  # the links: tests/test_batch_conditions.py
    ok = setup("s2", "sosmc", 0.2)
    out = run_batch([hw, ok, windy, field])
    assert_same(out[0], run_scalar(hw))
    assert_same(out[1], run_scalar(ok))
    assert_same(out[2], run_scalar(windy))
    assert_same(out[3], run_scalar(field))


# -------------------------------------------------------------------------- sosmc_hw on arrays
HW_VEHICLES = (VEHICLE, params.load_vehicle(vehicle="px4-sihsim-quadx"),  # drag, motor lag
               params.load_vehicle(vehicle="ardupilot-quad"))  # quadratic drag
MISMATCH = dc.replace(IDEAL, name="mismatch", mismatch=dc.replace(
    IDEAL.mismatch, mass_fraction=0.1, inertia_fraction=(0.1, -0.1, 0.05)))
STATE_COLUMNS = ("x", "y", "z", None, None, None, "p", "q", "r", "phi", "theta", "psi")


def hardware(scenario: str, duration: float) -> list[SimSetup]:
    """sosmc_hw on both actuators at 1 kHz, 250 Hz, 50 Hz and 333 Hz, every Euler-rate source,
    the shipped vehicle and two with drag (H13b; one with lagging motors), half mismatched."""
    kinds = [(a, d, r) for a in ("ideal", "motors") for d, r in (
        (1, "measured"), (4, "differentiated"), (20, "rebuilt"), (3, "measured"))]
    return [setup(scenario, "sosmc_hw", duration, vehicle=HW_VEHICLES[i % 3], actuator=a,
                  decimation=d, euler_rates=r, conditions=MISMATCH if i % 2 else IDEAL)
            for i, (a, d, r) in enumerate(kinds)]


def history(s: SimSetup) -> dict[str, np.ndarray]:
    return simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop, s.actuator,
                    s.decimation, euler_rates=s.euler_rates, conditions=s.conditions).history


def assert_rows_are_the_history(states: np.ndarray, j: int, h: dict[str, np.ndarray],
                                rows: int) -> None:
    """Sample j's plant state (rows, 12, N) is the history's, bit for bit, on its first rows."""
    for i, c in enumerate(STATE_COLUMNS):
        if c is not None:
            np.testing.assert_array_equal(states[:rows, i, j], h[c][:rows], err_msg=c)


@pytest.mark.parametrize("scenario,duration", [("s1", 0.6), ("s2", 1.2), ("s3", 0.6)])
def test_hardware_law_is_the_scalar_simulator_bit_for_bit(scenario: str,
                                                          duration: float) -> None:
    """sosmc_hw samples of every rate and Euler-rate source in one control class per actuator:
    every row's state is each one's history, its max errors (the attitude reference's
    included) exactly and its RMSE to rounding the scalar outcome (s2: the d3 pulse starts at
    1 s)."""
    setups = hardware(scenario, duration)
    assert all(batchable(s) for s in setups)
    group = Group(setups)
    assert len(group.loops) == 2
    rows: list[np.ndarray] = []
    outcomes = group.run(lambda k, x: rows.append(np.array(x)))
    states = np.stack(rows)
    for j, s in enumerate(setups):
        h = history(s)
        assert len(h["t_s"]) == len(states) == s.steps + 1
        assert_rows_are_the_history(states, j, h, len(states))
        ref = outcome_of_history(h)
        assert ref.bounded
        for k in ("x", "y", "z", "phi", "theta"):  # psi: the history's is wrapped always
            assert outcomes[j].max_abs[k] == ref.max_abs[k], k
        assert_same(outcomes[j], ref)
    assert run_batch(setups[::-1]) == outcomes[::-1]


def test_diverging_hardware_samples_end_where_the_scalar_ones_do() -> None:
    """A controller's model (and plant) with huge rotor inertia diverges in tenths of a
    second: each such sample ends at the scalar simulator's step, its rows equal until then,
    and the others stay the scalar simulator's (the group drops the ended ones: a third)."""
    good = hardware("s3", 0.4)[2:6]
    bad = [setup("s3", "sosmc_hw", 0.4, vehicle=dc.replace(VEHICLE, rotor_inertia_kg_m2=ri),
                 actuator=a, decimation=d) for ri, a, d in ((0.1, "ideal", 5),
                                                            (1.0, "motors", 1))]
    setups = [bad[0], *good[:2], bad[1], *good[2:]]
    out = run_batch(setups)
    rows: list[np.ndarray] = []
    Group(setups).run(lambda k, x: rows.append(np.array(x)))
    states = np.stack(rows)
    for j, (s, o) in enumerate(zip(setups, out, strict=True)):
        assert_same(o, run_scalar(s))
        assert o.bounded == (s not in bad)
        assert 0 < o.steps < s.steps if s in bad else o.steps == s.steps
        try:
            h = history(s)
        except SimulationDiverged as exc:
            h = exc.history
        assert_rows_are_the_history(states, j, h, min(len(h["t_s"]), o.steps + 1))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # as Group.run, errstate
def test_hardware_law_on_given_states_is_the_scalar_law(monkeypatch: pytest.MonkeyPatch) -> (
        None):
    """The class's control on arbitrary states, row after row, against HardwareSOSMC.update
    on each sample's: the same commands and attitude references bit for bit, through tilts
    and rates that saturate the motors (yaw limited too) and rates so large that the torques
    overflow (the law holds its last command, its observers stepped on)."""
    holds: list[int] = []
    hold = HardwareSOSMC._hold
    monkeypatch.setattr(HardwareSOSMC, "_hold", lambda self, r: holds.append(1) or hold(self, r))
    setups = [setup(("s1", "s3")[i % 2], "sosmc_hw", 1.0, vehicle=HW_VEHICLES[i % 3],
                    decimation=(1, 4, 20)[i % 3]) for i in range(12)]
    models = [params.plant_params(s.vehicle, s.scenario) for s in setups]
    law = HardwareClass(setups, None, models, models)
    scalar = [HardwareSOSMC(s.gains, s.vehicle, s.position_loop) for s in setups]  # type: ignore[arg-type]
    traj = make_trajectory(setups[0].scenario.trajectory)
    rng = np.random.default_rng(4)
    x = [rng.normal(0.0, 0.05, 12) for _ in range(12)]
    for k in range(40):
        t = 0.004 * k
        x = [a + rng.normal(0.0, 0.02, 12) for a in x]
        if k in (10, 11):  # tilted, spinning: motors and yaw saturated
            x[9], x[8] = x[9] + 0.6, rng.normal(0.0, 8.0, 12)
        if k in (20, 30):  # torques overflow for half the samples
            x[7] = np.where(np.arange(12) % 2 == 0, 1e160, x[7])
        law.ref = ref = traj(t)
        cmd = law.control(t, Seen.of_truth(x, Trig(x[9:12]), {}, False))
        for j, (hw, s) in enumerate(zip(scalar, setups, strict=True)):
            c, status = hw.update(t, to_vehicle_state(t, [float(a[j]) for a in x]), ref,
                                  s.scenario.ts_s * s.decimation)
            assert tuple(float(a[j]) for a in cmd) == (c.thrust_n, *c.torque_flu_nm), (k, j)
            assert (law.phi_ref[j], law.theta_ref[j]) == status.attitude_ref_rad[:2], (k, j)
        if k in (20, 30):
            x[7] = rng.normal(0.0, 0.05, 12)
    assert len(holds) == 12


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # as Group.run, errstate
def test_hardware_law_pieces_are_their_scalar_originals() -> None:
    """The motor envelope and the super-twisting law on arrays against the scalar ones, value
    by value, through their limits and branches."""
    rng = np.random.default_rng(7)
    n = 2000
    t_max = VEHICLE.max_thrust_n
    thrust = rng.uniform(-0.1 * t_max, 1.1 * t_max, n)
    tau = [rng.normal(0.0, s, n) for s in (0.3, 0.3, 0.05)]
    tau[2][:20] = 0.0
    v = arrays.VehicleArrays([VEHICLE] * n)
    env = hardware_law.Envelope(v.thrust_coeff_n_s2, v.drag_coeff_nm_s2, v.arm_length_m,
                                v.omega_max_rad_s, np.full(n, 0.2))
    got = env.limit(thrust, tuple(tau))  # type: ignore[arg-type]
    for i in range(n):
        ref = limit_command(float(thrust[i]), tuple(float(a[i]) for a in tau), VEHICLE, 0.2)
        assert tuple(float(g[i]) for g in got) == (ref.thrust_n, *ref.torque_flu_nm)
    sigma = np.concatenate([rng.normal(0.0, 2.0, n), [0.0, -0.0, 1e-12]])
    eps = np.where(np.arange(len(sigma)) % 5 == 0, 0.0, rng.uniform(0.0, 0.5, len(sigma)))
    v0, blocked = rng.uniform(-6.0, 6.0, len(sigma)), rng.integers(-1, 2, len(sigma)) * 1.0
    sg = hardware_law.sig(sigma, eps)
    new_v = hardware_law.twisting_step(v0, sg, sigma, eps, 4.0, 30.0, 5.0, 0.004, blocked)
    for i in range(len(sigma)):
        a, e = float(sigma[i]), float(eps[i])
        assert sg[i] == super_twisting.sig(a, e)
        assert hardware_law.sgn(sigma, eps)[i] == super_twisting.sgn(a, e)
        sta = super_twisting.SuperTwisting(4.0 / 1.5 * 4.0 / 1.5 / 1.0, 1.5, 1.1, 0.0, 5.0)
        sta.k1, sta.k2, sta.v = 4.0, 30.0, float(v0[i])
        sta.integrate(a, e, 0.004, float(blocked[i]))
        assert new_v[i] == sta.v


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # as Group.run, errstate
def test_hardware_observers_are_their_scalar_originals() -> None:
    """The Euler-rate differentiator (both branches, the periodic yaw) and the translational
    observer (its disturbance and bias clamps) over 300 steps of 40 samples."""
    rng = np.random.default_rng(11)
    n, steps = 40, 300
    dt = rng.choice([0.001, 0.004, 0.02], n)
    red = hardware_law.DifferentiatorArrays(dt, np.full(n, 1.5 * math.sqrt(10.0)),
                                            np.full(n, 11.0))
    obs = hardware_law.TranslationArrays(dt, 1.0 - np.exp(-5.0 * dt), np.full((3, n), 0.3),
                                         np.full((3, n), 20.0), np.where(dt > 0.002, 6.25, 0.0),
                                         np.full(n, 0.5))
    scalar_red = [[RobustDifferentiator(10.0, periodic=(i == 2)) for i in range(3)]
                  for _ in range(n)]
    scalar_obs = [TranslationObserver(5.0, (10.0, 10.0, 15.0), 0.5, 2.5 if dt[j] > 0.002 else 0.0)
                  for j in range(n)]
    for j, o in enumerate(scalar_obs):  # the same gains as the arrays'
        o._dt, o._k = float(dt[j]), tuple((float(obs.k_p[j]), 0.3, 20.0) for _ in range(3))
    f = rng.uniform(-3.0, 3.0, (3, n))
    pos, vel, acc = (rng.normal(0.0, 1.0, (3, n)) for _ in range(3))
    for k in range(steps):
        f = f + rng.normal(0.0, 0.02, (3, n)) * (1.0 + 100.0 * (rng.uniform(size=(3, n)) < 0.05))
        f[2] = arrays.wrap_pi(f[2])
        u = rng.normal(0.0, 1.0, (3, n))
        pos, vel = pos + rng.normal(0.0, 0.05, (3, n)), vel + rng.normal(0.0, 0.5, (3, n))
        est = red.start(f, u) if k == 0 else red.update(f, u)
        if k == 0:
            obs.start(pos, vel)
        else:
            obs.update(pos, vel, acc)
        for j in range(n):
            for i in range(3):
                assert est[i, j] == scalar_red[j][i].update(float(f[i, j]), float(u[i, j]),
                                                            float(dt[j]))
            p, w = scalar_obs[j].update(tuple(pos[:, j]), tuple(vel[:, j]), tuple(acc[:, j]),
                                        float(dt[j]))
            assert (p, w) == (tuple(obs.p[:, j]), tuple(obs.v[:, j]))
            assert scalar_obs[j].d == list(obs.d[:, j]) and scalar_obs[j].b == list(obs.b[:, j])


def test_numpy_sines_are_libm_sines() -> None:
    """The engine takes numpy's sin and cos (batch.trig) for Python's math.sin and cos: the
    same values here, as its bitwise equality needs."""
    a = np.random.default_rng(2).uniform(-7.0, 7.0, 20000)
    assert np.sin(a).tolist() == [math.sin(x) for x in a.tolist()]
    assert np.cos(a).tolist() == [math.cos(x) for x in a.tolist()]


# ------------------------------------------------------------ array forms of scalar functions
def test_array_mixer_is_the_scalar_mixer_bit_for_bit() -> None:
    rng = np.random.default_rng(12)
    n = 4000
    v = dc.replace(VEHICLE, drag_coeff_nm_s2=1.5978e-7)
    t = rng.uniform(-60.0, 120.0, n)
    tx, ty = rng.normal(0.0, 3.0, n), rng.normal(0.0, 3.0, n)
    tz = rng.normal(0.0, 0.5, n)
    tz[:50] = 0.0
    tx[50:100] *= 1e6  # clamped demands
    mild = np.arange(n) % 4 == 0  # the rest near hover: a mostly unsaturated batch too
    t2, tx2, ty2, tz2 = (np.where(mild, a, b) for a, b in ((t, 13.0), (tx, 0.01), (ty, 0.0),
                                                              (tz, 0.001)))
    for inputs in ((t, tx, ty, tz), (t2, tx2, ty2, tz2)):
        got = arrays.mix(*inputs, arrays.VehicleArrays([v] * n))
        kinds = []
        for i in range(n):
            ref = mix(*(float(a[i]) for a in inputs), v)
            assert tuple(float(g[i]) for g in got) == ref.omega_sq
            kinds.append(ref.saturated)
        assert 0 < sum(kinds) < n


def test_array_helpers_are_their_scalar_originals() -> None:
    rng = np.random.default_rng(3)
    a = rng.uniform(-20.0, 20.0, 3000)
    b = rng.uniform(-20.0, 20.0, 3000)
    sq = tuple(rng.uniform(-1e5, 1e6, 3000) for _ in range(4))
    wrapped, angles, wg = arrays.wrap_pi(a), arrays.atan2(a, b), arrays.rotor_speed_sum(sq)
    for i in range(len(a)):
        assert wrapped[i] == frames.wrap_pi(float(a[i]))
        assert angles[i] == math.atan2(float(a[i]), float(b[i]))
        assert wg[i] == allocation.rotor_speed_sum(tuple(float(s[i]) for s in sq))


def test_atan2_compiled_and_mapped_are_math_atan2() -> None:
    """Both ways of arrays.atan2 (numba's compiled loop when installed, the map otherwise)
    give libm's values, signed zeros, infinities and NaN included."""
    rng = np.random.default_rng(5)
    y = np.concatenate([rng.normal(0.0, 3.0, 500), [0.0, -0.0, 0.0, -0.0, 1.0, np.inf, np.nan]])
    x = np.concatenate([rng.normal(0.0, 3.0, 500), [1.0, 1.0, -1.0, -1.0, -np.inf, np.inf, 1.0]])
    ref = [math.atan2(a, b) for a, b in zip(y.tolist(), x.tolist(), strict=True)]
    loops = [arrays._atan2_into]
    compiled = arrays.compiled_atan2()
    if compiled is not None:
        loops.append(compiled)
    for loop in loops:
        out = np.empty(len(y))
        loop(y, x, out)
        for got, want in zip(out.tolist(), ref, strict=True):
            assert got == want or (math.isnan(got) and math.isnan(want))
            assert math.copysign(1.0, got) == math.copysign(1.0, want)
    got = arrays.atan2(y, x)
    assert [v for v in got.tolist() if not math.isnan(v)] == [v for v in ref if not math.isnan(v)]
