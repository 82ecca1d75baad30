"""The compiled closed loop against the Python loop of ``sim.simulate`` (issue 12 item 2).

numba compiles the same functions the Python loop calls, so every recorded column must be the
Python loop's bit for bit: for the three paper laws, both Euler-rate sources it covers, held
controls (decimation), the ideal actuator and the mixer with and without motor lag, a plant
that differs from the controller's model, with the progress callback, and up to the row where a
loop diverges. numba comes with the test install.
"""

from __future__ import annotations

import dataclasses as dc
import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

from smc_offboard.conditions import IDEAL, Conditions, load_conditions
from smc_offboard.core import params
from smc_offboard.sim import compiled as sim_compiled
from smc_offboard.sim.loop import SimResult, SimulationDiverged, simulate

VEHICLE = params.load_vehicle()
LOOP = params.load_position_loop()
#: a plant whose rotors give 10 % more thrust than the controller's model (IdealActuator
#: then forwards A^-1 u through the real vehicle)
STRONGER = Conditions("stronger", motors=dc.replace(IDEAL.motors, thrust_coeff_error=0.1))
#: rotors that follow their speed command with a 20 ms lag
LAGGED = dc.replace(VEHICLE, motor_time_constant_s=0.02)


def fly(scenario: str, controller: str, compiled: bool, duration: float = 1.5,
        actuator: str = "ideal", vehicle: params.VehicleParams = VEHICLE,
        **kw: object) -> SimResult:
    sc = dc.replace(params.load_scenario(scenario), duration_s=duration)
    gains = kw.pop("gains", params.load_gains(controller))
    return simulate(sc, controller, gains, vehicle, LOOP, actuator, compiled=compiled,
                    **kw)  # type: ignore[arg-type]


def assert_identical(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape, k
        assert np.array_equal(a[k], b[k]), (k, np.max(np.abs(a[k] - b[k])))


@pytest.mark.parametrize(("scenario", "controller", "decimation", "euler_rates", "conditions",
                          "actuator", "vehicle"), [
    ("s1", "sosmc", 1, "measured", IDEAL, "ideal", VEHICLE),
    ("s2", "fosmc", 1, "measured", IDEAL, "ideal", VEHICLE),  # d3's pulse (0 <= t < 1 s)
    ("s3", "sosmc_hga", 1, "measured", IDEAL, "ideal", VEHICLE),  # d4 on (20)-(24)
    ("s3", "sosmc", 4, "rebuilt", IDEAL, "ideal", VEHICLE),  # 250 Hz, W omega from the gyro
    ("s2", "sosmc_hga", 20, "measured", IDEAL, "ideal", VEHICLE),  # 50 Hz: surfaces widened
    ("s3", "fosmc", 2, "rebuilt", STRONGER, "ideal", VEHICLE),
    ("s3", "sosmc", 1, "measured", IDEAL, "motors", LAGGED),  # mixer, rotors lagged every row
    ("s1", "sosmc_hga", 4, "rebuilt", STRONGER, "motors", VEHICLE),  # mixer, no lag
    ("s3", "fosmc", 5, "measured", STRONGER, "motors", LAGGED),
])
def test_the_compiled_loop_records_the_python_loops_history_bit_for_bit(
        scenario: str, controller: str, decimation: int, euler_rates: str,
        conditions: Conditions, actuator: str, vehicle: params.VehicleParams) -> None:
    kw = {"decimation": decimation, "euler_rates": euler_rates, "conditions": conditions,
          "actuator": actuator, "vehicle": vehicle}
    py = fly(scenario, controller, False, **kw)
    jit = fly(scenario, controller, True, **kw)
    assert len(py.history["t_s"]) == 1501
    assert_identical(py.history, jit.history)
    assert py.link == jit.link and py.link["setpoints_sent"] == 1500 // decimation + 1
    assert (py.control_rate_hz, py.euler_rates, py.actuator, py.thrust_max_n) == (
        jit.control_rate_hz, jit.euler_rates, jit.actuator, jit.thrust_max_n)
    # the flight is not trivially still: the law and the disturbance did something
    assert np.ptp(jit.history["tau_x_nm"]) > 1e-3


def test_more_disturbances_than_the_padding_fly_as_in_the_python_loop() -> None:
    """GIVEN a scenario of 5 disturbances on 18 (disturbance, state) pairs, beyond the compiled
    loop's padding (4 and 16: a type of its own) WHEN flown compiled and in Python THEN the
    same history bit for bit, and the disturbances moved the flight."""
    extra = [params.SineDisturbance("sine", 0.2 * (k + 1), 1.0 + k, (20, 21, 22), 0.1 * k)
             for k in range(4)]
    extra.append(params.PulseDisturbance("pulse", 0.5, 0.2, 0.8, tuple(range(14, 20))))
    sc = dc.replace(params.load_scenario("s1"), duration_s=1.0, disturbances=tuple(extra))
    assert len(sc.disturbances) > sim_compiled.DISTURBANCE_TERMS
    assert sum(len(d.channels) for d in extra) > sim_compiled.DISTURBANCE_PAIRS
    gains = params.load_gains("sosmc")
    py, jit = (simulate(sc, "sosmc", gains, VEHICLE, LOOP, compiled=c) for c in (False, True))
    assert_identical(py.history, jit.history)
    calm = simulate(dc.replace(sc, disturbances=()), "sosmc", gains, VEHICLE, LOOP,
                    compiled=True)
    assert not np.array_equal(calm.history["tau_x_nm"], jit.history["tau_x_nm"])


def test_progress_is_reported_in_chunks_without_changing_the_flight() -> None:
    seen: list[float] = []
    with_progress = fly("s3", "sosmc", True, progress=seen.append)
    assert_identical(with_progress.history, fly("s3", "sosmc", True).history)
    assert len(seen) >= 40 and seen == sorted(seen) and seen[-1] == 1.0


def test_a_diverging_loop_stops_at_the_same_row_with_the_same_history() -> None:
    g = params.load_gains("fosmc")
    absurd = dc.replace(g, lam=dc.replace(g.lam, phi=1e4, theta=1e4))
    out = []
    for compiled in (False, True):
        with pytest.raises(SimulationDiverged) as info:
            fly("s2", "fosmc", compiled, 0.5, gains=absurd)
        out.append(info.value)
    py, jit = out
    assert 0 < py.steps == jit.steps < 500
    assert_identical(py.history, jit.history)
    assert len(jit.history["t_s"]) in (jit.steps, jit.steps - 1)


def test_what_it_does_not_cover_runs_in_python_unless_compiled_is_required() -> None:
    sc = dc.replace(params.load_scenario("s1"), duration_s=0.05)
    gains = params.load_gains("sosmc")
    with pytest.raises(ValueError, match="no compiled loop"):
        simulate(sc, "sosmc", gains, VEHICLE, LOOP, "motors", conditions=load_conditions(
            "px4-ekf"), compiled=True)
    windy = load_conditions("windy")  # measured Euler rates in the world: the Python loop's
    with pytest.raises(ValueError, match="no compiled loop"):
        simulate(sc, "sosmc", gains, VEHICLE, LOOP, "ideal", conditions=windy, compiled=True)
    auto = simulate(sc, "sosmc", gains, VEHICLE, LOOP, "ideal", conditions=windy)
    assert_identical(auto.history, simulate(sc, "sosmc", gains, VEHICLE, LOOP, "ideal",
                                            conditions=windy, compiled=False).history)


def test_the_cache_key_follows_every_source_it_is_compiled_from(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An edited control law must not be served from a cache compiled from the old one."""
    src = tmp_path / "edited_law.py"
    src.write_text("def gain():\n    return 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("edited_law")
    try:
        monkeypatch.setattr(sim_compiled, "MODULES", (*sim_compiled.MODULES, module))
        before = sim_compiled._source_key()
        assert sim_compiled._source_key() == before
        src.write_text("def gain():\n    return 2.0\n")
        assert sim_compiled._source_key() != before
    finally:
        sys.modules.pop("edited_law", None)


def test_a_law_numba_cannot_compile_falls_back_to_the_python_loop_with_a_warning(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from numba.core.errors import TypingError

    def refuses(*args: object) -> None:
        raise TypingError("Unknown attribute 'setdefault' of type dict")

    monkeypatch.setattr(sim_compiled, "_compiled", lambda: refuses)
    monkeypatch.setattr(sim_compiled, "_broken", [])
    sc = dc.replace(params.load_scenario("s1"), duration_s=0.05)
    gains = params.load_gains("sosmc")
    with pytest.raises(sim_compiled.NotCompiled, match="setdefault"):
        simulate(sc, "sosmc", gains, VEHICLE, LOOP, "ideal", compiled=True)
    monkeypatch.setattr(sim_compiled, "_broken", [])
    with pytest.warns(RuntimeWarning, match="could not compile.*Python loop runs instead"):
        fallen = simulate(sc, "sosmc", gains, VEHICLE, LOOP, "ideal")
    assert_identical(fallen.history, simulate(sc, "sosmc", gains, VEHICLE, LOOP, "ideal",
                                              compiled=False).history)
    assert not sim_compiled.available()  # and it is not tried again in this process


def test_the_warning_names_what_numba_could_not_type_and_where() -> None:
    import time

    import numba
    from numba.core.errors import NumbaError

    def law(x: float) -> float:
        return x * time.perf_counter()  # numba knows no time module

    def loop(x: float) -> float:
        return law(x)

    numba.extending.register_jitable(law)
    with pytest.raises(NumbaError) as info:
        numba.njit(loop)(1.0)
    why = sim_compiled._reason(info.value)
    assert "perf_counter" in why and "test_sim_compiled.py" in why, why
