"""The batch run with command statistics: the engine's outcomes unchanged, and per flight the
saturated share and the thrust total variation equal to the scalar simulator's metrics."""

from __future__ import annotations

import dataclasses

import pytest

from smc_offboard.analysis.metrics import compute_metrics
from smc_offboard.batch import SimSetup, run_batch, run_batch_commands
from smc_offboard.core import params
from smc_offboard.sim.loop import simulate


def _setup(controller: str, gains: object, vehicle: params.VehicleParams,
           loop: params.PositionLoopParams) -> SimSetup:
    sc = dataclasses.replace(params.load_scenario("s1"), duration_s=0.6)
    return SimSetup(sc, controller, gains, vehicle, loop, "motors", 1, "differentiated")


@pytest.mark.parametrize("controller", ["sosmc", "sosmc_hw"])
def test_command_stats_match_the_scalar_metrics(controller: str, gains: dict[str, object],
                                          vehicle: params.VehicleParams,
                                          position_loop: params.PositionLoopParams) -> None:
    s = _setup(controller, gains[controller], vehicle, position_loop)
    other = dataclasses.replace(s, scenario=dataclasses.replace(
        s.scenario, initial=dataclasses.replace(s.scenario.initial,
                                                pos_offset_enu_m=(0.0, 0.0, -0.2))))
    probed = run_batch_commands([s, other])
    assert [p.outcome for p in probed] == run_batch([s, other])
    r = simulate(s.scenario, s.controller, s.gains, s.vehicle, s.position_loop, s.actuator,
                 s.decimation, euler_rates=s.euler_rates)
    m = compute_metrics(r.history, "s1", controller, 0.0)
    assert probed[0].thrust_tv_n_s == pytest.approx(m["chattering"]["thrust"], rel=1e-9)
    assert probed[0].saturated_fraction == pytest.approx(m["saturated_fraction"], abs=1e-12)
    if controller == "sosmc":  # the paper's bang-bang thrust saturates the mixer
        assert probed[0].saturated_fraction > 0.05
    assert probed[1].thrust_tv_n_s != probed[0].thrust_tv_n_s


def test_a_setup_that_is_not_batchable_is_refused(gains: dict[str, object],
                                                  vehicle: params.VehicleParams,
                                                  position_loop: params.PositionLoopParams
                                                  ) -> None:
    s = dataclasses.replace(_setup("sosmc_hw", gains["sosmc_hw"], vehicle, position_loop),
                            actuator="rotor")
    with pytest.raises(ValueError, match="flight 0 .*not batchable"):
        run_batch_commands([s])
