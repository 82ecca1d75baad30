"""The compiled loop of ``sosmc_hw`` (:mod:`smc_offboard.sim.compiled_hw`) against the Python loop
of ``sim.simulate`` (issue 23 item 1).

numba compiles the functions the Python loop calls and the loop takes each random stream's draws
in the order the Python loop takes them, so every recorded column and the links' counts must be
the Python loop's bit for bit: under ``ideal`` and each realistic condition file (estimate
noise, bias and lag, link latency, jitter and loss, wind with Dryden gusts, mismatch, motor lag,
centre of gravity, battery), with both actuators, several control rates and every Euler-rate
source. What the compiled loop does not cover runs in the Python loop (a replayed estimate, a
gap of more than ``PERIODS`` control periods).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from smc_offboard.conditions import IDEAL, Conditions, load_conditions
from smc_offboard.core import params
from smc_offboard.sim import compiled_hw
from smc_offboard.sim.loop import SimResult, simulate

VEHICLE = params.load_vehicle()
LOOP = params.load_position_loop()
GAINS = params.load_gains("sosmc_hw")
FIELD = load_conditions("field")
#: everything at once, harder than field: a second-order bias walk, 12 ms estimate lag, 30 %
#: loss with jitter, the centre of gravity off in both axes, a battery started low
ROUGH = dc.replace(
    FIELD, name="rough", seed=11,
    estimate=dc.replace(FIELD.estimate, bias_order=2, lag_s=0.012,
                        vel_offset_m_s=(0.02, -0.01, 0.0)),
    link=dc.replace(FIELD.link, loss_fraction=0.3, telemetry_jitter_s=0.01),
    mismatch=dc.replace(FIELD.mismatch, cog_offset_flu_m=(0.01, -0.02, 0.0)),
    battery=dc.replace(FIELD.battery, thrust_scale_start=0.97))


def fly(conditions: Conditions, compiled: bool, scenario: str = "s3", duration: float = 2.0,
        **kw: object) -> SimResult:
    sc = dc.replace(params.load_scenario(scenario), duration_s=duration)
    gains = kw.pop("gains", GAINS)
    vehicle = kw.pop("vehicle", VEHICLE)
    return simulate(sc, "sosmc_hw", gains, vehicle, LOOP, conditions=conditions,  # type: ignore[arg-type]
                    compiled=compiled, **kw)  # type: ignore[arg-type]


def assert_identical(a: SimResult, b: SimResult) -> None:
    assert a.history.keys() == b.history.keys()
    for k in a.history:
        assert a.history[k].shape == b.history[k].shape, k
        assert np.array_equal(a.history[k], b.history[k]), (
            k, np.max(np.abs(a.history[k] - b.history[k])))
    assert a.link == b.link
    assert (a.control_rate_hz, a.euler_rates, a.actuator, a.conditions, a.seed,
            a.thrust_max_n) == (b.control_rate_hz, b.euler_rates, b.actuator, b.conditions,
                                b.seed, b.thrust_max_n)


@pytest.mark.parametrize(("conditions", "scenario", "actuator", "decimation", "euler_rates"), [
    (IDEAL, "s3", "motors", 4, "measured"),  # 250 Hz, d4 on (20)-(24)
    (IDEAL, "s2", "ideal", 1, "rebuilt"),  # d3's pulse
    (FIELD, "s3", "motors", 4, "measured"),  # smc-sim --conditions field --rate 250
    (FIELD, "s1", "ideal", 2, "differentiated"),
    (load_conditions("windy"), "s2", "motors", 20, "measured"),  # 50 Hz
    (load_conditions("px4-ekf"), "s3", "motors", 1, "rebuilt"),
    (load_conditions("px4-sih"), "s3", "motors", 4, "measured"),  # second-order bias walk
    (load_conditions("ardupilot-sitl"), "s1", "motors", 5, "measured"),
    (ROUGH, "s3", "motors", 2, "measured"),
])
def test_the_compiled_loop_records_the_python_loops_history_bit_for_bit(
        conditions: Conditions, scenario: str, actuator: str, decimation: int,
        euler_rates: str) -> None:
    kw: dict[str, object] = {"actuator": actuator, "decimation": decimation,
                             "euler_rates": euler_rates}
    py = fly(conditions, False, scenario, 2.0, **kw)
    jit = fly(conditions, True, scenario, 2.0, **kw)
    assert len(py.history["t_s"]) == 2001
    assert_identical(py, jit)
    assert py.link["telemetry_sent"] == 2000 // decimation + 1
    if conditions.link.loss_fraction >= 0.02:  # the loss draws were taken, messages lost
        assert py.link["telemetry_lost"] > 0 and py.link["setpoints_lost"] > 0
    assert np.ptp(jit.history["thrust_n"]) > 1e-2 and np.ptp(jit.history["tau_x_nm"]) > 1e-4


def test_the_airframe_drag_in_the_wind_and_the_laws_drag_model_alike() -> None:
    vehicle = params.load_vehicle(vehicle="ardupilot-quad")
    assert any(vehicle.drag_linear_n_s_m) or any(vehicle.drag_quadratic_n_s2_m2)
    kw = {"actuator": "motors", "decimation": 4, "vehicle": vehicle,
          "gains": dc.replace(params.load_gains("sosmc_hw"), drag_model=True)}
    assert_identical(fly(FIELD, False, **kw), fly(FIELD, True, **kw))  # type: ignore[arg-type]


def test_another_seed_gives_another_flight_alike_in_both_loops() -> None:
    a, b = fly(FIELD, True, seed=5), fly(FIELD, True, seed=6)
    assert not np.array_equal(a.history["x"], b.history["x"])
    assert_identical(fly(FIELD, False, seed=6), b)


def test_progress_is_reported_without_changing_the_flight() -> None:
    seen: list[float] = []
    assert_identical(fly(FIELD, True, progress=seen.append), fly(FIELD, False))
    assert len(seen) >= 40 and seen[-1] == 1.0 and seen == sorted(seen)


def test_a_replayed_estimate_runs_in_the_python_loop() -> None:
    replay = load_conditions("px4-sih-replay-sosmc_hw-attitude-s1")
    with pytest.raises(ValueError, match="no compiled loop"):
        fly(replay, True, "s1", duration=0.2)
    sc = dc.replace(params.load_scenario("s1"), duration_s=0.2)
    auto = simulate(sc, "sosmc_hw", GAINS, VEHICLE, LOOP, "motors", conditions=replay)
    assert_identical(auto, fly(replay, False, "s1", duration=0.2, actuator="motors"))


def test_a_gap_beyond_the_tabled_periods_runs_in_the_python_loop(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """With 30 % loss two samples in a row are lost: a gap of 3 periods, beyond a table of 2."""
    monkeypatch.setattr(compiled_hw, "PERIODS", 2)
    with pytest.raises(ValueError, match="more than 2 control periods"):
        fly(ROUGH, True)
    py = fly(ROUGH, False)
    assert_identical(fly(ROUGH, None), py)  # type: ignore[arg-type]
    assert py.link["telemetry_lost"] > 0
