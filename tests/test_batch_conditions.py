"""The batch engine under realistic conditions against the scalar simulator (issue 23): each
sample's random streams are ``sim.simulate``'s, so its plant state is the history's bit for bit
at every row (the helpers: ``tests/test_batch.py``)."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest
from test_batch import STATE_COLUMNS, VEHICLE, assert_same
from test_batch import setup as sample

from smc_offboard.batch import SimSetup, batchable, run_batch, run_scalar
from smc_offboard.batch.estimate import BLOCK, lag_steps
from smc_offboard.batch.group import Group
from smc_offboard.batch.link import LinkArrays
from smc_offboard.batch.offboard_link import OffboardLinks
from smc_offboard.conditions import (
    Conditions,
    DelayLine,
    EstimateModel,
    load_conditions,
    stream,
)
from smc_offboard.conditions.schema import EstimateConditions, LinkConditions
from smc_offboard.core import params
from smc_offboard.core.types import VehicleState
from smc_offboard.sim.loop import SimulationDiverged, simulate


def estimate_only(name: str, **kw: object) -> Conditions:
    """Condition file ``name``'s estimate (changed by ``kw``) and plant, instant links."""
    c = load_conditions(name)
    return dc.replace(c, name=f"{name}-estimate", link=LinkConditions(),
                      estimate=dc.replace(c.estimate, **kw))


ESTIMATES = (estimate_only("px4-ekf"),  # Gauss-Markov, 5 ms lag
             estimate_only("px4-sih"),  # second-order Gauss-Markov
             estimate_only("ardupilot-sitl"),  # offsets, +5.6 % thrust
             estimate_only("px4-ekf", bias_time_constant_s=0.0, lag_s=0.0123),  # random walk
             estimate_only("px4-sih", lag_s=0.003, pos_sigma_m=(0.0, 0.0, 0.0)))
KINDS = (("sosmc_hw", "motors", 4, "measured"), ("px4_cascade", "motors", 2, "measured"),
         ("sosmc", "ideal", 1, "measured"), ("sosmc_hga", "motors", 5, "differentiated"),
         ("fosmc", "ideal", 3, "rebuilt"), ("sosmc_hw", "ideal", 1, "rebuilt"))


def history(s: SimSetup) -> dict[str, np.ndarray]:
    try:
        return simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop,
                        s.actuator, s.decimation, euler_rates=s.euler_rates,
                        conditions=s.conditions, seed=s.seed).history
    except SimulationDiverged as exc:
        return exc.history


def rows_of(setups: list[SimSetup]) -> np.ndarray:
    """The group's plant state at every row: (rows, 12, N)."""
    rows: list[np.ndarray] = []
    Group(setups).run(lambda k, x: rows.append(np.array(x)))
    return np.stack(rows)


def assert_rows(states: np.ndarray, setups: list[SimSetup]) -> None:
    for j, s in enumerate(setups):
        h = history(s)
        n = min(len(h["t_s"]), len(states))
        for i, c in enumerate(STATE_COLUMNS):
            if c is not None:
                np.testing.assert_array_equal(states[:n, i, j], h[c][:n], err_msg=(j, c))


class Spy:
    """A Generator's draws, recorded by kind and size."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng, self.calls = rng, []  # type: ignore[var-annotated]

    def __getattr__(self, name: str) -> object:
        def draw(size: object = None) -> object:
            self.calls.append((name, size))
            return getattr(self.rng, name)(size)
        return draw


def assert_batch_is_scalar(setups: list[SimSetup], diverging: bool = False,
                           linked: int | None = None) -> None:
    """Every setup batchable; each row's state its history's, each outcome run_scalar's, the
    same on two threads; ``diverging``: at least one sample left the bound; ``linked``: that
    sample flies otherwise with instant links (the link matters)."""
    assert all(batchable(s) for s in setups)
    states, out = rows_of(setups), run_batch(setups)
    assert not diverging or sum(not o.bounded for o in out) >= 1
    for j, (s, o) in enumerate(zip(setups, out, strict=True)):
        assert_same(o, run_scalar(s))
        assert_rows(states[:o.steps + 1, :, j:j + 1], [s])
    if linked is not None:
        s = setups[linked]
        instant = dc.replace(s, conditions=dc.replace(s.conditions, link=LinkConditions()))
        assert not np.array_equal(history(instant)["x"], history(s)["x"])
    assert run_batch(setups, threads=2) == out


def test_normal_blocks_are_successive_draws() -> None:
    """What the engine's pre-drawn blocks rely on: one Generator call for B rows of 12 gives
    the numbers of B calls for 12 (and EstimateModel draws nothing else)."""
    a, b = stream(7, "estimate"), stream(7, "estimate")
    block = a.standard_normal((BLOCK, 12))
    assert all((block[i] == b.standard_normal(12)).all() for i in range(BLOCK))
    for c in ESTIMATES:
        m = EstimateModel(c.estimate, stream(3, "estimate"))
        spy = Spy(m.rng)
        m.rng = spy  # type: ignore[assignment]
        m.push(VehicleState(0.0, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3))
        for k in range(5):
            m.estimate(0.01 * k)
        assert spy.calls and set(spy.calls) == {("standard_normal", 12)}


def test_lag_steps_are_the_scalar_models() -> None:
    h, n = 0.001, 300
    for lag in (0.005, 0.0123, 0.003, 1e-13, 0.02):
        m = EstimateModel(EstimateConditions(lag_s=lag), stream(0, "estimate"))
        back = lag_steps(lag, h, n)
        for k in range(n + 1):
            m.push(VehicleState(k * h, (float(k), 0.0, 0.0), (0.0,) * 3, (0.0,) * 3,
                                (0.0,) * 3))
            assert m.true_lagged().pos_enu_m[0] == k - back[k], (lag, k)


@pytest.mark.parametrize("scenario", ["s1", "s3"])
def test_estimate_models_are_the_scalar_simulators_bit_for_bit(scenario: str) -> None:
    """Every controller on every estimate model (noise, Gauss-Markov of both orders, random
    walk, offsets, lag; seeds given and the files'), at mixed rates in one group: each row's
    state is its history's; the outcomes are run_scalar's."""
    setups = [sample(scenario, c, 0.4, actuator=a, decimation=d, euler_rates=r,
                    conditions=ESTIMATES[i % len(ESTIMATES)], seed=None if i % 3 else 100 + i)
              for i, (c, a, d, r) in enumerate(KINDS * 2)]
    assert all(batchable(s) for s in setups)
    assert_rows(rows_of(setups), setups)
    out = run_batch(setups)
    for s, o in zip(setups, out, strict=True):
        assert_same(o, run_scalar(s))
    assert run_batch(setups, threads=2) == out


def test_estimate_models_survive_ended_samples() -> None:
    """Diverging samples are dropped from the group: the others' estimates (their streams,
    walks and lagged truth) go on as the scalar simulator's."""
    absurd = dc.replace(VEHICLE, rotor_inertia_kg_m2=1.0)
    setups = [sample("s3", c, 0.5, actuator=a, decimation=d, euler_rates=r,
                    conditions=ESTIMATES[i % len(ESTIMATES)],
                    vehicle=absurd if i % 3 == 1 else VEHICLE)
              for i, (c, a, d, r) in enumerate(k for k in KINDS if k[0] != "px4_cascade")]
    out = run_batch(setups)
    assert sum(not o.bounded for o in out) >= 1
    for s, o in zip(setups, out, strict=True):
        assert_same(o, run_scalar(s))


def instant_links(name: str, **kw: object) -> Conditions:
    """Condition file ``name`` with instant links (``kw`` replace its sections)."""
    return dc.replace(load_conditions(name), name=f"{name}-instant", link=LinkConditions(), **kw)


FIELD = instant_links("field")
WORLDS = (FIELD, instant_links("windy"),  # wind, Dryden gusts, rotor drag; + CoG, battery
          dc.replace(FIELD, wind=dc.replace(FIELD.wind, turbulence=dc.replace(
              FIELD.wind.turbulence, model="none"))),  # a steady wind
          dc.replace(FIELD, mismatch=dc.replace(FIELD.mismatch, cog_offset_flu_m=(0.01, -0.02,
                                                                                  0.0))))


def test_the_world_is_the_scalar_simulators_bit_for_bit() -> None:
    """Wind (steady, Dryden gusts on each sample's stream) through rotor drag and an airframe's
    drag, the centre of gravity, the battery and the motors, with the estimates: each row's
    state is its history's until the sample ends (one leaves the bound), the outcomes
    run_scalar's."""
    sih = params.load_vehicle(vehicle="px4-sihsim-quadx")  # airframe drag
    setups = [sample("s1", c, 0.5, actuator=a, decimation=d, euler_rates=r,
                     conditions=WORLDS[i % len(WORLDS)], seed=None if i % 3 else 50 + i,
                     vehicle=sih if i % 4 == 1 else VEHICLE)
              for i, (c, a, d, r) in enumerate(KINDS * 2)]
    assert all(batchable(s) for s in setups)
    states, out = rows_of(setups), run_batch(setups)
    for j, (s, o) in enumerate(zip(setups, out, strict=True)):
        assert_same(o, run_scalar(s))
        assert_rows(states[:o.steps + 1, :, j:j + 1], [s])
    assert run_batch(setups, threads=2) == out


def test_every_law_is_batchable_under_links() -> None:
    for name in ("px4-ekf", "field", "windy", "px4-sih"):
        for controller in ("sosmc_hw", "sosmc", "fosmc", "sosmc_hga", "px4_cascade"):
            assert batchable(sample("s2", controller, 0.2, conditions=load_conditions(name)))
    assert batchable(sample("s2", "px4_cascade", 0.2, conditions=FIELD))
    assert batchable(sample("s2", "sosmc_hw", 0.2, gains=params.load_gains("sosmc_hw"),
                           conditions=estimate_only("px4-sih")))


LINKED = ("field", "windy", "px4-ekf", "px4-sih", "ardupilot-sitl", "ideal")


def test_link_arrays_are_the_scalar_delay_lines() -> None:
    """Each sample's link (latency, jitter, loss; its stream given or the file's) delivers
    the scalar DelayLine's messages on the same rows, and counts the same sent and lost."""
    setups = [sample("s1", "sosmc_hw", 0.3, conditions=load_conditions(n),
                     seed=None if i % 2 else 7 + i) for i, n in enumerate(LINKED * 2)]
    h, pick = 0.001, np.random.default_rng(0)
    for source in ("telemetry", "setpoints"):
        links = LinkArrays(setups, source, 2, h)
        lines = [getattr(DelayLine, source)(s.conditions.link, stream(
            s.conditions.seed if s.seed is None else s.seed, source)) for s in setups]
        for k in range(3000):
            t = k * h
            j = np.flatnonzero(pick.random(len(setups)) < 0.5)
            links.send(j, t, np.array([np.full(len(j), t), j.astype(float)]))
            for i in j.tolist():
                lines[i].send(t, (t, float(i)))
            recv, msg = links.receive_picked(t)
            took = np.zeros(len(setups), dtype=bool)
            took[recv] = True
            got = np.full((2, len(setups)), np.nan)
            got[:, recv] = msg
            for i, line in enumerate(lines):
                m = line.receive(t)
                assert (m is not None) == took[i], (source, k, i)
                assert m is None or m == (got[0, i], got[1, i]), (source, k, i)
        assert links.sent.tolist() == [line.sent for line in lines]
        assert links.lost.tolist() == [line.lost for line in lines]
        assert links.lost.any()


def test_the_cascade_under_links_is_the_scalar_simulators_bit_for_bit() -> None:
    """px4_cascade (onboard) under every condition file, links included: the reference held
    as received over the setpoint link (delayed, jittered, lost), on the estimate and in the
    world; each row's state is its history's, the outcomes run_scalar's."""
    setups = [sample("s1", "px4_cascade", 0.5, actuator=a, decimation=d,
                     conditions=load_conditions(n), seed=None if i % 3 else 40 + i)
              for i, (n, (a, d)) in enumerate((n, k) for n in LINKED
                                              for k in (("motors", 2), ("ideal", 1)))]
    assert_batch_is_scalar(setups, linked=4)


def test_sosmc_hw_under_links_is_the_scalar_simulators_bit_for_bit() -> None:
    """sosmc_hw (offboard) under every condition file, links included: the estimate sent on
    each control step, the law stepped on each message that arrives (at its send time, over
    the periods since the last one: 1 to several under jitter and loss), its command over the
    setpoint link held by the actuator; mixed rates and actuators, a sample that diverges;
    each row's state is its history's, the outcomes run_scalar's."""
    absurd = dc.replace(VEHICLE, rotor_inertia_kg_m2=1.0)
    kinds = (("motors", 4, "measured"), ("ideal", 1, "rebuilt"), ("motors", 5, "differentiated"))
    setups = [sample("s3", "sosmc_hw", 1.0, actuator=a, decimation=d, euler_rates=r,
                     conditions=load_conditions(n), seed=None if i % 3 else 40 + i,
                     vehicle=absurd if i % 7 == 3 else VEHICLE)
              for i, (n, (a, d, r)) in enumerate((n, k) for n in LINKED for k in kinds)]
    assert_batch_is_scalar(setups, diverging=True, linked=0)


SLIDING = (("sosmc", "ideal", 1, "measured"), ("sosmc_hga", "motors", 5, "differentiated"),
           ("fosmc", "ideal", 3, "rebuilt"), ("sosmc", "motors", 4, "differentiated"),
           ("sosmc_hga", "ideal", 2, "measured"), ("fosmc", "motors", 1, "differentiated"))


def test_the_paper_laws_under_links_are_the_scalar_simulators_bit_for_bit() -> None:
    """sosmc, fosmc, sosmc_hga (offboard) under every condition file: each stepped on the
    messages that arrive at their send times (surfaces, HGA poles and command filters of the
    periods since the last message; the Euler rates measured, rebuilt or differentiated
    between messages), in one group with sosmc_hw and px4_cascade, samples that diverge; each
    row's state is its history's, the outcomes run_scalar's."""
    absurd = dc.replace(VEHICLE, rotor_inertia_kg_m2=1.0)
    kinds = (*SLIDING, ("sosmc_hw", "motors", 4, "measured"),
             ("px4_cascade", "motors", 2, "measured"))
    setups = [sample("s1", c, 0.6, actuator=a, decimation=d, euler_rates=r,
                     conditions=load_conditions(n), seed=None if i % 3 else 60 + i,
                     vehicle=absurd if i % 5 == 2 else VEHICLE)
              for i, (n, (c, a, d, r)) in enumerate((n, k) for n in LINKED for k in kinds)]
    assert_batch_is_scalar(setups, diverging=True)


def test_offboard_steps_are_the_scalar_loops() -> None:
    """Control periods since the last message: max(1, round(dt / period)), 1 at the first."""
    setups = [sample("s1", "sosmc_hw", 0.3, conditions=load_conditions("field"))] * 3
    period = np.full(3, 0.004)
    links = OffboardLinks(setups, 0.001, 12, period, np.zeros((4, 3)))
    recv = np.arange(3)
    assert links.steps(recv, np.array([0.0, 0.001, 0.002])).tolist() == [1, 1, 1]
    got = links.steps(recv, np.array([0.004, 0.011, 0.020]))
    assert got.tolist() == [max(1, round((a - b) / 0.004)) for a, b in
                            ((0.004, 0.0), (0.011, 0.001), (0.020, 0.002))]
