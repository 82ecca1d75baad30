"""The robust objective against a hand computation on known outcome arrays."""

from __future__ import annotations

import statistics

import numpy as np
import pytest

from smc_offboard.tune.config import Limits
from smc_offboard.tune.objective import PENALTY_M, FlightArrays, flight_error, robust, score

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
