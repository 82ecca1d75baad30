"""The robust objective against a hand computation on known outcome arrays."""

from __future__ import annotations

import dataclasses
import statistics

import numpy as np
import pytest

from smc_offboard.tune.config import Limits
from smc_offboard.tune.objective import (
    PENALTY_M,
    FlightArrays,
    axis_error,
    flight_error,
    robust,
    score,
    split_last,
)

INF = float("inf")


def _arrays() -> list[FlightArrays]:
    # scenario A: 2 candidates x 3 draws; candidate 1's last draw left the bound at step 250/1000
    a = FlightArrays(
        rmse_xyz=np.array([[[0.10, 0.20, 0.05], [0.30, 0.10, 0.10], [0.20, 0.20, 0.20]],
                           [[0.05, 0.04, 0.03], [0.06, 0.02, 0.01], [INF, INF, INF]]]),
        bounded=np.array([[True, True, True], [True, True, False]]),
        steps=np.array([[1000, 1000, 1000], [1000, 1000, 250]]), total_steps=1000,
        saturated_fraction=np.array([[0.0, 0.0, 0.0], [0.03, 0.03, 0.03]]),
        thrust_tv_1_s=np.array([[2.0, 2.0, 2.0], [12.0, 12.0, 12.0]]))
    b = FlightArrays(
        rmse_xyz=np.array([[[0.4, 0.1, 0.1], [0.1, 0.5, 0.1], [0.1, 0.1, 0.6]],
                           [[0.1, 0.1, 0.1], [0.1, 0.1, 0.1], [0.1, 0.1, 0.1]]]),
        bounded=np.ones((2, 3), dtype=bool), steps=np.full((2, 3), 2000), total_steps=2000,
        saturated_fraction=np.array([[0.0, 0.0, 0.0], [0.03, 0.03, 0.03]]),
        thrust_tv_1_s=np.array([[4.0, 4.0, 4.0], [12.0, 12.0, 12.0]]))
    return [a, b]


def _hand(errors: list[float]) -> float:
    return statistics.mean(errors) + 2.0 * statistics.stdev(errors)


def test_flight_error_is_the_max_axis_rmse_or_the_divergence_penalty() -> None:
    a = _arrays()[0]
    err = flight_error(a)
    assert err[0].tolist() == [0.20, 0.30, 0.20]
    # left at step 250 of 1000: 10 m x (2 - 0.25)
    assert err[1].tolist() == pytest.approx([0.05, 0.06, 17.5])


def test_robust_is_mean_plus_two_sample_stds() -> None:
    assert robust(np.array([[0.2, 0.3, 0.2]]))[0] == pytest.approx(_hand([0.2, 0.3, 0.2]))
    assert robust(np.array([[0.7]]))[0] == 0.7  # one draw: itself


def test_score_by_hand() -> None:
    s = score(_arrays(), Limits(saturation_max=0.01, thrust_tv_max_1_s=10.0))
    ja = [_hand([0.2, 0.3, 0.2]), _hand([0.05, 0.06, 17.5])]
    jb = [_hand([0.4, 0.5, 0.6]), 0.1]  # candidate 1: no spread
    assert s.robust_by_scenario[0] == pytest.approx(ja)
    assert s.robust_by_scenario[1] == pytest.approx(jb)
    assert s.objective == pytest.approx([(ja[0] + jb[0]) / 2, (ja[1] + jb[1]) / 2])
    assert s.saturation == pytest.approx([0.0, 0.03])
    assert s.thrust_tv == pytest.approx([3.0, 12.0])
    # candidate 0 feasible; candidate 1: saturation 3x its limit (+2), thrust TV 1.2x (+0.2)
    assert s.violation == pytest.approx([0.0, 2.2])
    assert s.penalised == pytest.approx([s.objective[0], s.objective[1] + PENALTY_M * 2.2])


def _flights(err: list[list[float]], bounded: list[list[bool]] | None = None,
             steps: int = 1000) -> FlightArrays:
    """Flights with RMSE (e, e / 2, e / 4): max-axis error e; unbounded ones at step 500."""
    e = np.array(err)
    ok = np.ones(e.shape, dtype=bool) if bounded is None else np.array(bounded)
    rmse = np.where(ok[..., None], np.stack([e, e / 2, e / 4], axis=-1), INF)
    return FlightArrays(rmse, ok, np.where(ok, steps, 500), steps, np.zeros(e.shape),
                        np.zeros(e.shape))


def _nominal(xyz: list[list[float]], bounded: list[bool]) -> FlightArrays:
    r = np.array(xyz)[:, None, :]
    ok = np.array(bounded)[:, None]
    return FlightArrays(np.where(ok[..., None], r, INF), ok, np.where(ok, 1000, 500), 1000,
                        np.zeros(ok.shape), np.zeros(ok.shape))


def test_no_scenario_and_no_nominal_axis_worse_than_the_reference_by_hand() -> None:
    # 3 candidates, the last the reference (the start gains)
    a = _flights([[0.1, 0.2, 0.3], [0.2, 0.2, 0.2], [0.1, 0.1, 0.4]])
    b = _flights([[0.3, 0.3, 0.3], [0.5, 0.5, 0.5], [0.4, 0.4, 0.4]])
    nom_a = _nominal([[0.009, 0.0009, 0.003], [1.0, 1.0, 1.0], [0.010, 0.0005, 0.002]],
                     [True, False, True])
    nom_b = _nominal([[0.02, 0.02, 0.02]] * 3, [True, True, True])
    tight = Limits(scenario_max=1.0, nominal_max=1.0, nominal_floor_m=0.001)
    s = score([a, b], tight, [nom_a, nom_b], ref=2)
    ra = [0.2 + 2 * 0.1, 0.2, 0.2 + 2 * (0.03 ** 0.5)]
    assert s.robust_by_scenario[0] == pytest.approx(ra)
    assert s.robust_by_scenario[1] == pytest.approx([0.3, 0.5, 0.4])
    # candidate 0: scenarios A and B better; nominal x 0.9 of the reference's, y 0.9 mm under
    # the 1 mm floor (the reference's 0.5 mm), z 1.5x: excess 0.5
    # candidate 1: B 0.5 / 0.4 (+0.25); its nominal A left the bound at step 500 of 1000:
    # 10 m x 1.5 = 15 m on every axis, against 10, 1 (the floor) and 2 mm
    v1 = 0.25 + (15 / 0.010 - 1) + (15 / 0.001 - 1) + (15 / 0.002 - 1)
    assert s.violation == pytest.approx([0.5, v1, 0.0])
    # the penalty per unit: 1 m, or 10 x the reference's objective (0.47 m here) where more
    j_ref = (ra[2] + 0.4) / 2
    assert s.objective[2] == pytest.approx(j_ref)
    assert s.penalised == pytest.approx(s.objective + 10 * j_ref * np.array([0.5, v1, 0.0]))
    assert s.nominal_rmse is not None
    assert s.nominal_rmse[0, 1].tolist() == [15.0, 15.0, 15.0]
    loose = score([a, b], dataclasses.replace(tight, scenario_max=1.3, nominal_max=1.1),
                  [nom_a, nom_b], ref=2)
    assert loose.violation[0] == pytest.approx(0.003 / (1.1 * 0.002) - 1)
    assert loose.violation[2] == 0.0
    # without a reference, neither applies
    assert score([a, b], tight, [nom_a, nom_b]).violation.tolist() == [0.0, 0.0, 0.0]


def test_split_last_parts_the_draws_from_the_nominal_column() -> None:
    f = _flights([[0.1, 0.2, 0.7], [0.3, 0.4, 0.8]])
    draws, nom = split_last(f)
    assert np.allclose(flight_error(draws), [[0.1, 0.2], [0.3, 0.4]], rtol=0, atol=1e-15)
    assert np.allclose(flight_error(nom), [[0.7], [0.8]], rtol=0, atol=1e-15)
    assert nom.total_steps == draws.total_steps == 1000


def test_axis_error_is_the_bound_penalty_on_every_axis_of_an_unbounded_flight() -> None:
    f = _flights([[0.2, 0.4]], [[True, False]])
    assert np.allclose(axis_error(f), [[[0.2, 0.1, 0.05], [15.0, 15.0, 15.0]]], rtol=0,
                       atol=1e-15)
