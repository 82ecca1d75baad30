"""The evaluator's two paths give the same flights: a scenario's nominal flight flown apart
(``fly_apart``: the compiled scalar loop where numba is there) and in the batch engine
(``fly``), for several candidates; and the search flies the nominal flights whole."""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest

from smc_offboard.core import params
from smc_offboard.sim import compiled
from smc_offboard.tune.config import TuneConfig
from smc_offboard.tune.draws import nominal_setups
from smc_offboard.tune.evaluate import Evaluator, fly, fly_apart
from smc_offboard.tune.run import load_problem


def _gains() -> list[params.SOSMCHWGains]:
    hand = params.load_gains("sosmc_hw")
    soft = dc.replace(hand, xy_kp_1_s2=0.5 * hand.xy_kp_1_s2, xy_kd_1_s=0.5 * hand.xy_kd_1_s)
    return [hand, soft]


def test_a_nominal_flight_apart_is_the_batch_engines() -> None:
    assert compiled.available()  # the test extra brings numba: the compiled path is the one
    nominal = nominal_setups("ardupilot-quad", ("s1", "s3"), 250.0, 3.0, params.PARAMS_DIR)
    gains = _gains()
    for nom in nominal:
        apart, batch = fly_apart([nom], gains), fly([nom], gains)
        assert apart["rmse_xyz"].shape == batch["rmse_xyz"].shape == (2, 1, 3)
        np.testing.assert_allclose(apart["rmse_xyz"], batch["rmse_xyz"], rtol=1e-12, atol=0)
        assert np.array_equal(apart["bounded"], batch["bounded"])
        assert np.array_equal(apart["steps"], batch["steps"])
        assert np.all(np.isnan(apart["saturated_fraction"]))
        # the two gain sets fly differently: the comparison is not of one flight with itself
        assert not np.allclose(apart["rmse_xyz"][0], apart["rmse_xyz"][1])


def test_the_evaluator_runs_both_at_once_in_scenario_order() -> None:
    nominal = nominal_setups("ardupilot-quad", ("s1", "s3"), 250.0, 2.0, params.PARAMS_DIR)
    gains = _gains()
    out = Evaluator().run([[n, n] for n in nominal], gains, apart=[[n] for n in nominal])
    assert len(out) == 4
    for k, nom in enumerate(nominal):
        assert out[k].rmse_xyz.shape == (2, 2, 3) and out[2 + k].rmse_xyz.shape == (2, 1, 3)
        np.testing.assert_allclose(out[2 + k].rmse_xyz[:, 0], out[k].rmse_xyz[:, 1], rtol=1e-12)
        assert out[2 + k].total_steps == nom.steps


@pytest.mark.parametrize("holdout", [0.0, 3.0])
def test_the_search_flies_the_nominal_flights_as_long_as_the_held_out_ones(
        holdout: float, tmp_path: Path) -> None:
    cfg = TuneConfig("ardupilot-quad", tmp_path, "ideal", ("s1", "s3"), 12, 6, 2, 3,
                     tune_duration_s=2.0, holdout_duration_s=holdout, workers=0)
    p = load_problem(cfg)
    for sc, nom in zip(("s1", "s3"), p.nominal, strict=True):
        whole = params.load_scenario(sc).duration_s
        assert nom.scenario.duration_s == (whole if holdout == 0.0 else holdout)
