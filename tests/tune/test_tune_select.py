"""The choice of what ``smc-sim tune`` writes (tune/select.py) against hand-built outcomes."""

from __future__ import annotations

import numpy as np
import pytest

from smc_offboard.tune.config import Limits
from smc_offboard.tune.objective import FlightArrays, candidates, columns
from smc_offboard.tune.select import choose, segment


def _flights(err: list[list[float]]) -> FlightArrays:
    """Bounded flights with RMSE (e, e / 2, e / 4) per candidate (rows) and draw (columns)."""
    e = np.array(err)
    return FlightArrays(np.stack([e, e / 2, e / 4], axis=-1), np.ones(e.shape, dtype=bool),
                        np.full(e.shape, 1000), 1000, np.zeros(e.shape), np.zeros(e.shape))


def _nominal(xyz: list[list[float]]) -> FlightArrays:
    r = np.array(xyz)[:, None, :]
    n = r.shape[0]
    return FlightArrays(r, np.ones((n, 1), dtype=bool), np.full((n, 1), 1000), 1000,
                        np.zeros((n, 1)), np.zeros((n, 1)))


def test_segment_runs_from_the_start_to_the_mean() -> None:
    pts = segment(np.array([0.0, 1.0]), np.array([0.4, -1.0]), (1.0, 0.5, 0.0))
    assert [p.tolist() for p in pts] == [[0.4, -1.0], [0.2, 0.0], [0.0, 1.0]]


def test_the_best_admissible_point_is_chosen_never_one_worse_nominally() -> None:
    # 4 points, the start (index 3) last; one scenario, two validation draws each
    val = _flights([[0.10, 0.12],   # best J, but its nominal y is 1.15x the start's
                    [0.15, 0.15],   # admissible: J 0.15
                    [0.12, 0.30],   # its robust error (mean + 2 std 0.47) above the start's
                    [0.20, 0.20]])  # the start: robust 0.20
    nom = _nominal([[0.0100, 0.0230, 0.0005],
                    [0.0100, 0.0200, 0.0009],   # z 0.9 mm: under the 1 mm floor, allowed
                    [0.0050, 0.0050, 0.0050],
                    [0.0100, 0.0200, 0.0005]])
    lim = Limits(nominal_max=1.1, nominal_floor_m=0.001)
    ch = choose([val], [nom], lim, ref=3)
    assert ch.admissible.tolist() == [False, True, False, True]
    assert ch.index == 1
    assert ch.violation[0] == pytest.approx(0.023 / (1.1 * 0.020) - 1)
    assert ch.nominal_rmse[0, 0].tolist() == [0.0100, 0.0230, 0.0005]
    # at 1.2x the first point's 15 % is allowed, and it is the best
    assert choose([val], [nom], Limits(nominal_max=1.2), ref=3).index == 0


def test_the_start_when_nothing_else_is_admissible() -> None:
    val = _flights([[0.3, 0.3], [0.1, 0.1]])
    nom = _nominal([[0.01, 0.01, 0.01], [0.01, 0.01, 0.01]])
    saturated = FlightArrays(val.rmse_xyz, val.bounded, val.steps, val.total_steps,
                             np.array([[0.5, 0.5], [0.5, 0.5]]), val.thrust_tv_1_s)
    # the other point's robust error is above the start's
    assert choose([val], [nom], Limits(), ref=1).index == 1
    # the start breaks an absolute limit too: it is still what is written
    ch = choose([saturated], [nom], Limits(), ref=1)
    assert ch.index == 1 and ch.admissible.tolist() == [False, True]


def test_columns_and_candidates_take_draws_and_rows() -> None:
    f = _flights([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    part = candidates(columns(f, slice(1, 3)), [1, 0])
    assert part.rmse_xyz[..., 0].tolist() == [[0.5, 0.6], [0.2, 0.3]]
    assert part.steps.shape == (2, 2) and part.total_steps == 1000
