"""``smc-sim bench``'s runs through the batch engine against ``sim.simulate`` (issue 23).

The batch engine's histories (``batch.history``) must be ``simulate``'s columns row for row,
including flights that leave the campaigns' 10 m bound and flights that diverge (with
``SimulationDiverged``'s text); and the bench's records through the engine
(``batch.bench_runs.run``) must be those through ``simulate`` (``sim.bench.run``): bit for bit
for the sliding laws and ``sosmc_hw``, whose batch plant state is the scalar one bit for bit;
``px4_cascade`` to :data:`CASCADE_REL`. Scenarios are cut to half a second so that this file
takes seconds.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from smc_offboard.batch import SimSetup, bench_runs
from smc_offboard.batch.history import HISTORY_COLUMNS, run_batch_histories
from smc_offboard.conditions import load_conditions
from smc_offboard.control import CONTROLLERS
from smc_offboard.core import params
from smc_offboard.sim import bench
from smc_offboard.sim.loop import SimulationDiverged, simulate

#: ``px4_cascade`` in the batch engine uses numpy's ``hypot`` and ``asin``, which differ from
#: ``math``'s by an ulp now and then (``batch/cascade.py``); its law is smooth, so over a flight
#: the difference stays a few ulps of the states (``tests/test_batch.py`` bounds the outcome at
#: 1e-9). 1e-9 relative leaves six orders of magnitude of room and still fails on any real
#: difference (a switched sign, a missed message, a different seed: >= 1e-3).
CASCADE_REL = 1e-9
#: The same absolute floor for numbers that are rounding around zero (a smooth law's power
#: above 20 Hz is 1e-20 N^2 m^2 and less).
CASCADE_ABS = 1e-15


def short_scenarios(tmp_path: Path, duration_s: float = 0.5) -> tuple[str, ...]:
    out = []
    for name in ("s1", "s3"):
        d = yaml.safe_load(params.scenario_path(name).read_text())
        d.update(duration_s=duration_s)
        p = tmp_path / f"{name}_short.yaml"
        p.write_text(yaml.safe_dump(d))
        out.append(str(p))
    return tuple(out)


def flat(v: Any, path: str = "") -> dict[str, Any]:
    """A record as {dotted path: leaf} (lists of numbers as leaves)."""
    if isinstance(v, dict):
        return {k: x for key, item in v.items() for k, x in flat(item, f"{path}.{key}").items()}
    return {path: v}


def assert_records_equal(got: dict[str, Any], ref: dict[str, Any]) -> None:
    a, b = flat(got), flat(ref)
    assert a.keys() == b.keys()
    exact = got["controller"] != "px4_cascade"
    for k, x in a.items():
        y = b[k]
        if k.endswith("wall_s"):  # timing, not a result
            continue
        if exact or not isinstance(y, float | list):
            assert x == y, (got["controller"], got["condition"], k)
        else:
            assert x == pytest.approx(y, rel=CASCADE_REL, abs=CASCADE_ABS), (got["controller"], k)


def test_bench_records_through_the_batch_engine_are_simulates(tmp_path: Path) -> None:
    """Two scenarios x the five controllers x field (links with loss, wind, gusts, model
    errors, motor lag) and PX4 SIH's world on its vehicle x two seeds: every record of the
    batch path equals the scalar one's; on one process or two the same."""
    spec = bench.BenchSpec(short_scenarios(tmp_path), CONTROLLERS,
                           ("field", "px4-sih@px4-sihsim-quadx"), seeds=2)
    ref = bench.run(spec, 2)
    got = bench_runs.run(spec, 2)
    assert len(got) == len(ref) == 2 * 5 * 2 * 2
    assert all(r["metrics"] is not None for r in ref)
    for g, r in zip(got, ref, strict=True):
        assert_records_equal(g, r)
    one = bench_runs.run(spec, 1)
    for g, o in zip(got, one, strict=True):
        assert flat(g) | {".metrics.wall_s": 0} == flat(o) | {".metrics.wall_s": 0}


def _setup(controller: str, scenario: str = "s3", duration: float = 0.4,
           **kw: Any) -> SimSetup:
    sc = dc.replace(params.load_scenario(scenario), duration_s=duration)
    return SimSetup(sc, controller, kw.pop("gains", params.load_gains(controller)),
                    params.load_vehicle(), params.load_position_loop(), **kw)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the scalar world's overflow to inf
def test_histories_are_simulates_columns_beyond_the_bound_and_until_divergence() -> None:
    """A flight that starts 11 m away (outside the campaigns' bound, finite all along), two
    that diverge (the paper's FOSMC with lambda 1e4 ends on a non-finite state; one of them
    under field: links with loss, wind) and ordinary ones under px4-ekf and with instant
    links: each history column is ``simulate``'s row for row, and a diverged flight has
    ``SimulationDiverged``'s text."""
    g = params.load_gains("fosmc")
    absurd = dc.replace(g, lam=dc.replace(g.lam, phi=1e4, theta=1e4))
    far = _setup("sosmc", "s1", actuator="ideal")
    far = dc.replace(far, scenario=dc.replace(far.scenario, initial=dc.replace(
        far.scenario.initial, pos_offset_enu_m=(0.0, 0.0, -11.0))))
    ekf = load_conditions("px4-ekf")
    setups = [dc.replace(far, scenario=dc.replace(far.scenario, name="far")),
              _setup("fosmc", gains=absurd, actuator="ideal"),
              _setup("sosmc_hw", conditions=ekf, seed=7, decimation=4),
              _setup("fosmc", gains=absurd, conditions=load_conditions("field"), seed=3,
                     actuator="ideal"),
              _setup("px4_cascade", conditions=ekf, seed=5, decimation=4),
              _setup("sosmc_hga", euler_rates="differentiated", decimation=4)]
    flights = run_batch_histories(setups)
    diverged = 0
    for s, f in zip(setups, flights, strict=True):
        try:
            r = simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop,
                         s.actuator, s.decimation, euler_rates=s.euler_rates,
                         conditions=s.conditions, seed=s.seed)
            h, failed = r.history, None
            assert f.link == r.link and f.control_rate_hz == r.control_rate_hz
        except SimulationDiverged as exc:
            h, failed, diverged = exc.history, str(exc), diverged + 1
        assert f.failed == (None if failed is None else failed.partition(" (")[0])
        rows = len(h["t_s"])
        assert rows > 0 and all(len(v) == rows for v in f.history.values()), s.controller
        for c in HISTORY_COLUMNS:
            if s.controller == "px4_cascade":
                np.testing.assert_allclose(f.history[c], h[c], rtol=CASCADE_REL,
                                           atol=CASCADE_ABS, err_msg=c)
            else:
                np.testing.assert_array_equal(f.history[c], h[c], err_msg=(s.controller, c))
    assert diverged == 2
    assert math.isfinite(float(np.max(np.abs(flights[0].history["z"])))) and float(
        np.max(np.abs(flights[0].history["z"] - flights[0].history["z_ref"]))) > 10.0
