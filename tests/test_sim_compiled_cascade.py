"""The compiled loop under conditions (:mod:`smc_offboard.sim.compiled_hw`) for ``px4_cascade``
and the paper's laws, against the Python loop of ``sim.simulate`` (issue 23).

``px4_cascade`` is onboard: the loop sends the reference on the setpoint link at each control
step and steps the cascade on the estimate with the reference that link delivered; the paper's
laws are offboard, as ``sosmc_hw`` (``tests/test_sim_compiled_hw.py``), with differentiated or
rebuilt Euler rates. numba compiles the functions the Python loop calls, so every recorded
column and the links' counts must be the Python loop's bit for bit, under ``ideal`` and each
realistic condition file. Where Python's float arithmetic is not libm's (``math.hypot``,
``x ** 2``), :mod:`smc_offboard.sim.exact_math` stands in, equal to the last bit.
"""

from __future__ import annotations

import dataclasses as dc
import math
from typing import Any

import numpy as np
import pytest
from test_sim_compiled_hw import assert_identical

from smc_offboard.conditions import IDEAL, Conditions, load_conditions
from smc_offboard.core import params
from smc_offboard.sim import compiled, compiled_hw, exact_math
from smc_offboard.sim.loop import SimResult, simulate

VEHICLE = params.load_vehicle()
LOOP = params.load_position_loop()
FIELD = load_conditions("field")
#: 30 % loss with jitter: runs of lost samples, gaps of several control periods
LOSSY = dc.replace(FIELD, name="lossy", seed=11,
                   link=dc.replace(FIELD.link, loss_fraction=0.3, telemetry_jitter_s=0.01))


def fly(controller: str, conditions: Conditions, compiled: bool | None, scenario: str = "s3",
        duration: float = 2.0, **kw: object) -> SimResult:
    sc = dc.replace(params.load_scenario(scenario), duration_s=duration)
    return simulate(sc, controller, params.load_gains(controller), VEHICLE, LOOP,
                    conditions=conditions, compiled=compiled, **kw)  # type: ignore[arg-type]


def _magnitudes(n: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    scale = rng.choice([1.0, 1e-3, 1e3, 1e-160, 1e150, 1e-310], n)
    v = rng.standard_normal(n) * scale
    v[:6] = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324]
    return v


def test_the_stand_ins_give_pythons_arithmetic_to_the_last_bit() -> None:
    """``math.hypot`` is CPython's own algorithm and ``x ** 2`` libm's pow: numba's hypot and
    LLVM's folded ``x * x`` differ in the last bit (here: hundreds of 200,000)."""
    import numba

    from smc_offboard.autopilots import px4_cascade as loops

    assert compiled._registered()

    @numba.njit
    def both(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, q = np.empty(len(a)), np.empty(len(a))
        for i in range(len(a)):
            h[i], q[i] = loops.hypot(a[i], b[i]), loops.square(a[i])
        return h, q

    a, b = _magnitudes(200_000), _magnitudes(200_000)[::-1].copy()
    hyp = np.array([math.hypot(x, y) for x, y in zip(a.tolist(), b.tolist(), strict=True)])
    sq = np.array([x ** 2 for x in a.tolist()])
    plain = np.array([exact_math.cpython_hypot(x, y)
                      for x, y in zip(a.tolist(), b.tolist(), strict=True)])
    jit_h, jit_q = both(a, b)
    for got in (plain, jit_h):
        assert np.array_equal(got, hyp, equal_nan=True)
    assert np.array_equal(jit_q, sq, equal_nan=True)
    assert np.count_nonzero(sq != a * a) > 50  # the stand-in is needed: pow(x, 2) is not x x


@pytest.mark.parametrize(("conditions", "scenario", "actuator", "decimation"), [
    (IDEAL, "s3", "motors", 4),  # d4 on (20)-(24)
    (FIELD, "s3", "motors", 4),  # smc-sim --controller px4_cascade --conditions field
    (load_conditions("windy"), "s2", "ideal", 2),  # d3's pulse
    (load_conditions("px4-ekf"), "s1", "motors", 1),
    (load_conditions("px4-sih"), "s3", "motors", 4),
    (load_conditions("ardupilot-sitl"), "s1", "motors", 5),
    (LOSSY, "s3", "motors", 2),  # references lost and late: the last one held
])
def test_px4_cascade_compiled_records_the_python_loops_history_bit_for_bit(
        conditions: Conditions, scenario: str, actuator: str, decimation: int) -> None:
    kw: dict[str, Any] = {"actuator": actuator, "decimation": decimation}
    py = fly("px4_cascade", conditions, False, scenario, **kw)
    jit = fly("px4_cascade", conditions, True, scenario, **kw)
    assert_identical(py, jit)
    assert py.link["setpoints_sent"] == 2000 // decimation + 1 and py.link["telemetry_sent"] == 0
    if conditions.link.loss_fraction >= 0.02:
        assert py.link["setpoints_lost"] > 0
    assert np.ptp(jit.history["thrust_n"]) > 1e-2 and np.ptp(jit.history["tau_x_nm"]) > 1e-4


@pytest.mark.parametrize(("controller", "conditions", "scenario", "euler_rates", "decimation"), [
    ("sosmc", IDEAL, "s3", "differentiated", 4),  # smc-sim bench's ideal cells
    ("sosmc", FIELD, "s3", "differentiated", 4),
    ("fosmc", load_conditions("windy"), "s2", "differentiated", 4),
    ("sosmc_hga", load_conditions("px4-ekf"), "s3", "differentiated", 4),
    ("sosmc_hga", load_conditions("px4-sih"), "s1", "rebuilt", 2),
    ("fosmc", load_conditions("ardupilot-sitl"), "s3", "rebuilt", 5),
    ("sosmc", LOSSY, "s3", "differentiated", 2),  # gaps: the law of several periods
])
def test_the_paper_laws_compiled_under_conditions_record_the_python_loops_history(
        controller: str, conditions: Conditions, scenario: str, euler_rates: str,
        decimation: int) -> None:
    kw: dict[str, Any] = {"actuator": "motors", "decimation": decimation,
                             "euler_rates": euler_rates}
    py = fly(controller, conditions, False, scenario, **kw)
    jit = fly(controller, conditions, True, scenario, **kw)
    assert_identical(py, jit)
    assert py.link["telemetry_sent"] == 2000 // decimation + 1
    assert np.ptp(jit.history["thrust_n"]) > 1e-2


def test_measured_euler_rates_under_an_estimate_run_in_the_python_loop() -> None:
    """The estimate carries the true Euler rates, which the loop's stored truth has not."""
    with pytest.raises(ValueError, match="no compiled loop"):
        fly("sosmc", FIELD, True, duration=0.1, euler_rates="measured")
    auto = fly("sosmc", FIELD, None, duration=0.1, euler_rates="measured")
    assert_identical(auto, fly("sosmc", FIELD, False, duration=0.1, euler_rates="measured"))


def test_a_paper_laws_gap_beyond_the_tabled_periods_runs_in_the_python_loop(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(compiled_hw, "PERIODS", 2)
    kw: dict[str, Any] = {"euler_rates": "differentiated", "decimation": 2}
    with pytest.raises(ValueError, match="more than 2 control periods"):
        fly("sosmc", LOSSY, True, **kw)
    assert_identical(fly("sosmc", LOSSY, None, **kw), fly("sosmc", LOSSY, False, **kw))
