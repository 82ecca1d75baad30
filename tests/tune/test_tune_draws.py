"""The nominal flight beside the draws: the vehicle file itself under ideal conditions, flown as
the draws are (the same batch group), and the draws perturbed as the module says."""

from __future__ import annotations

import dataclasses

from smc_offboard.batch.engine import group_key
from smc_offboard.conditions import load_conditions
from smc_offboard.core import params
from smc_offboard.tune.draws import make_draws, nominal_setups

SCEN = ("s1", "s3")


def test_the_nominal_flight_is_the_vehicle_file_under_ideal_conditions() -> None:
    cond = load_conditions("field", params.PARAMS_DIR)
    draws = make_draws("ardupilot-quad", cond, "field", SCEN, 1, 250.0, 6.0,
                       params.PARAMS_DIR, 2)
    nominal = nominal_setups("ardupilot-quad", SCEN, 250.0, 6.0, params.PARAMS_DIR)
    vehicle = params.load_vehicle(vehicle="ardupilot-quad")
    assert [s.scenario.name for s in nominal] == list(SCEN)
    for k, nom in enumerate(nominal):
        drawn = draws.base_setups([0, 1])[k]
        assert nom.conditions.ideal and not drawn[0].conditions.ideal
        assert nom.vehicle == vehicle
        # nothing drawn: the plant is the file's (the draws' mass and inertias are U(±20 %))
        assert nom.scenario == dataclasses.replace(params.load_scenario(SCEN[k]),
                                                   duration_s=6.0)
        assert drawn[0].scenario != nom.scenario
        assert (nom.decimation, nom.actuator, nom.euler_rates) == (
            drawn[0].decimation, drawn[0].actuator, drawn[0].euler_rates) == (
            4, "motors", "differentiated")
        # one batch group with the draws: flying it beside them adds samples, not rows
        assert group_key(nom) == group_key(drawn[0]) == group_key(drawn[1])
        assert nom.steps == 6000
